#!/usr/bin/env bash
# The default experiment (`make run`): inside a private network namespace, start two
# simulated controllers (rt_ctrl --backend sim) and learn the badminton return with the
# settings of the task config's [train] table. Output in runs/<timestamp>/, with
# runs/latest pointing at the newest run. Extra arguments go to `learner train`.
set -euo pipefail
cd "$(dirname "$0")/.."

py=.venv/bin/python
rt_ctrl=${RT_CTRL:-build/rt_ctrl}
if [ ! -x "$rt_ctrl" ]; then
    echo "run_default.sh: $rt_ctrl missing; run \`make build\` first" >&2
    exit 1
fi

stamp=$(date +%Y%m%d-%H%M%S)
out=runs/$stamp
mkdir -p runs
ln -sfn "$stamp" runs/latest

# `learner train` prints the run's headline figures and the plot paths when done
# (learner.wam.store.summary.headline; summary.json keeps everything).
scripts/netns_run.sh "$py" -m learner.cli train --task wam-badminton --workers 2 \
    --rt-ctrl "$rt_ctrl" --out "$out" "$@"
