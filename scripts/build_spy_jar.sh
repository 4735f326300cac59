#!/usr/bin/env bash
# The LCM types as a Java jar, for lcm-spy (docs/lcm.md): lcm-gen -j, javac, jar.
#   scripts/build_spy_jar.sh OUT_JAR LCM_JAR TYPE.lcm...
# Without a JDK (no javac or jar on PATH) it says so and exits 0: the jar is optional.
# Up to date (newer than every .lcm file): nothing to do.
set -euo pipefail
out=$1; lcm_jar=$2; shift 2
if ! command -v javac >/dev/null 2>&1 || ! command -v jar >/dev/null 2>&1; then
  echo "lcm-spy types jar: skipped (no JDK: javac/jar not on PATH)"; exit 0
fi
if [ ! -f "$lcm_jar" ]; then
  echo "lcm-spy types jar: skipped (no lcm.jar at $lcm_jar)"; exit 0
fi
if [ -f "$out" ]; then
  newer=0; for f in "$@"; do [ "$f" -nt "$out" ] && newer=1; done
  [ $newer = 0 ] && exit 0
fi
work=$(dirname "$out")/spy-jar.tmp
rm -rf "$work"; mkdir -p "$work/src" "$work/classes"
lcm-gen -j --jpath "$work/src" "$@"
javac -nowarn -cp "$lcm_jar" -d "$work/classes" $(find "$work/src" -name '*.java')
jar cf "$out.tmp" -C "$work/classes" .
mv "$out.tmp" "$out"
rm -rf "$work"
echo "lcm-spy types jar: $out"
