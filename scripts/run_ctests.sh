#!/usr/bin/env bash
# Run the C unit-test binaries; each prints its checks and exits non-zero on failure.
set -u
pass=0; fail=0
for t in "$@"; do
  if "$t"; then pass=$((pass+1)); else echo "FAILED: $t"; fail=$((fail+1)); fi
done
echo "ctest: $pass passed, $fail failed"
[ "$fail" -eq 0 ]
