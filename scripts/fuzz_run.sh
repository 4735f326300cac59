#!/usr/bin/env bash
# Run the C fuzz targets (libFuzzer, ASan + UBSan): first every committed input once
# (tests/fuzz/regress/<t>: inputs that once crashed; tests/fuzz/corpus/<t>: seeds),
# then a fuzzing run, and print executions and crashes per target.
#   scripts/fuzz_run.sh quick|soak FUZZ_BUILD_DIR TARGET...
#   quick: 20000 runs or 20 s per target (make test); soak: 10^6 runs (make soak)
# New inputs go to FUZZ_BUILD_DIR/work/<t> (the committed corpus is never written);
# a crashing input is written to FUZZ_BUILD_DIR/crash/<t>/: copy it to
# tests/fuzz/regress/<t>/ when fixing it.
set -u
mode=$1; dir=$2; shift 2
case "$mode" in
  quick) run_opts=(-runs=20000 -max_total_time=20) ;;
  soak)  run_opts=(-runs=1000000) ;;
  *) echo "usage: $0 quick|soak DIR TARGET..." >&2; exit 2 ;;
esac
declare -A maxlen=([can]=1536 [toml]=8192 [strike]=8192)   # LCM targets: 4096
# The channel of each receiver target (lcmtypes/receivers.toml), for the report.
declare -A channel=()
while read -r name chan; do channel[$name]=$chan; done < <(python3 -c '
import tomllib
ch = tomllib.load(open("lcmtypes/channels.toml", "rb"))["channels"]
for r in tomllib.load(open("lcmtypes/receivers.toml", "rb"))["receiver"]:
    for t in r["types"]:
        c = ch[r["channel"]]
        print(r["name"] + "__" + t, c + "<id>" if c.endswith("_") else c)' 2>/dev/null)
fail=0
for t in "$@"; do
  bin="$dir/fuzz_$t"
  work="$dir/work/$t"; crash="$dir/crash/$t"
  mkdir -p "$work" "$crash" "tests/fuzz/regress/$t"
  common=(-max_len="${maxlen[$t]:-4096}" -timeout=10 -rss_limit_mb=2048 -print_final_stats=1
          -artifact_prefix="$crash/")
  log="$dir/fuzz_$t.$mode.log"
  # 1. replay: every regression input and seed, once.
  if ! "$bin" "${common[@]}" -runs=0 "tests/fuzz/regress/$t" "tests/fuzz/corpus/$t" >"$log.replay" 2>&1; then
    echo "fuzz $t: a committed input fails (see $log.replay)"; tail -30 "$log.replay"; fail=1; continue
  fi
  nreg=$(find "tests/fuzz/regress/$t" -type f ! -name '.*' | wc -l)
  # 2. fuzz.
  start=$(date +%s)
  "$bin" "${common[@]}" "${run_opts[@]}" "$work" "tests/fuzz/corpus/$t" >"$log" 2>&1
  rc=$?
  secs=$(( $(date +%s) - start ))
  execs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$log" | tail -1)
  crashes=$(find "$crash" -type f | wc -l)
  what=$t; [ -n "${channel[$t]:-}" ] && what="$t (channel ${channel[$t]})"
  echo "fuzz $what: ${execs:-?} executions in ${secs} s, $crashes crash(es), $nreg regression input(s) replayed"
  if [ $rc -ne 0 ] || [ "$crashes" -ne 0 ]; then
    echo "fuzz $t: FAILED (exit $rc); artifacts in $crash, log $log"; grep -m5 -E "ERROR|SUMMARY|runtime error" "$log"; fail=1
  fi
done
exit $fail
