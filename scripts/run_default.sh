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

# Prints summary.json when done; the lines below repeat its headline figures.
scripts/netns_run.sh "$py" -m learner.cli train --task wam-badminton --workers 2 \
    --rt-ctrl "$rt_ctrl" --out "$out" "$@"
echo

"$py" - "$out" <<'PY'
import json, sys
from pathlib import Path

out = Path(sys.argv[1])
s = json.loads((out / "summary.json").read_text())
rates = " ".join(f"{100 * r:.0f}" for r in s["return_rate_per_iteration"])
demo = s.get("demo_evaluation", {}).get("return_rate")
if "gamma_equiv_per_iteration" in s:
    g = sorted(v for v in s["gamma_equiv_per_iteration"] if v is not None)
    med = f"median {g[len(g) // 2]:.3g}" if g else "n/a"
    risk = f"ε = {s['algo_params'].get('epsilon')}; its temperature as γ = −1/η: {med}, risk-seeking by construction"
else:
    risk = f"γ = {s['gamma']:g}"
print(f"algorithm            {s['algo']} ({risk}), {s['workers']} workers")
if demo is not None:
    print(f"demonstration        {100 * demo:.1f} % of {s['demo_evaluation']['n']} serves returned")
print(f"return rate / iter   {rates}")
print(f"final mean policy    {100 * s['return_rate_final']:.1f} % of {s['final_evaluation']['n']} fresh serves returned")
print(f"rollouts             {s['rollouts_total']} in {s['wall_s']:.0f} s")
print(f"summary              {out / 'summary.json'}")
for name, path in s["plots"].items():
    print(f"plot                 {path}")
PY
