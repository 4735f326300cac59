#!/usr/bin/env bash
# `make figures`: draw every figure of README.md and docs/ again from real runs and copy it
# into docs/figures/. Sources (made by the commands named; runs/ is not committed):
#
#   RUN (default runs/latest, `make run`)      learning_curve.png, landing_points.png
#   RUN/play, RUN/play_miss (`learner play`)   play_strike_3d.png, play_tracking.png,
#                                              play_strike.gif, play_miss_strike_3d.png
#   runs/sweep_toy (config/sweeps/toy_gamma.toml)  sweep_toy_*.png
#   runs/sweep_wam (config/sweeps/wam_gamma.toml)  sweep_wam_*.png
#   runs/wam_risk (`learner experiment wam-risk --return-task`)  wam_risk_*.png
#
# The run and its replays are made when missing (`make run`: about a minute; each play:
# about half a minute). The sweeps and the wam-risk experiment take minutes to half an
# hour: with MAKE_MISSING=1 they are run when missing, otherwise their figures are drawn
# again where their folders exist and skipped, with the command to make them, where not.
# A finished sweep run again only aggregates (its trials are done), which redraws it.
set -euo pipefail
cd "$(dirname "$0")/.."

py=.venv/bin/python
learner=".venv/bin/learner"
run=${1:-runs/latest}
out=docs/figures
make_missing=${MAKE_MISSING:-0}
skipped=()
mkdir -p "$out"

if [ ! -f "$run/summary.json" ]; then
    if [ "$run" = runs/latest ]; then
        scripts/run_default.sh --quiet
    else
        echo "figures.sh: $run: no summary.json (a finished learner train run); make one with \`make run\`" >&2
        exit 2
    fi
fi

# 1. the run's two figures (README.md, docs/training.md)
"$py" -m learner.wam.play.run_figures "$run"
cp "$run/learning_curve.png" "$run/landing_points.png" "$out/"

# 2. the final mean policy against 5 serves, and the first final-evaluation serve it missed
if [ ! -f "$run/play/play.json" ]; then
    scripts/netns_run.sh "$learner" play "$run" --serves 5 --out "$run/play"
else
    "$py" -c 'import sys; from pathlib import Path; from learner.wam.play.play_figures import render_dir; render_dir(Path(sys.argv[1]), Path(sys.argv[2]))' "$run/play" "$run"
fi
cp "$run/play/strike_3d.png" "$out/play_strike_3d.png"
cp "$run/play/tracking.png" "$out/play_tracking.png"
cp "$run/play/strike.gif" "$out/play_strike.gif"
miss=$("$learner" show "$run" --json | "$py" -c 'import json, sys; m = json.load(sys.stdin).get("final_missed") or []; print(m[0]["sample_id"] if m else "")')
if [ -n "$miss" ]; then
    if [ ! -f "$run/play_miss/play.json" ]; then
        scripts/netns_run.sh "$learner" play "$run" --sample "$miss" --out "$run/play_miss"
    else
        "$py" -c 'import sys; from pathlib import Path; from learner.wam.play.play_figures import render_dir; render_dir(Path(sys.argv[1]), Path(sys.argv[2]))' "$run/play_miss" "$run"
    fi
    cp "$run/play_miss/strike_3d.png" "$out/play_miss_strike_3d.png"
else
    skipped+=("play_miss_strike_3d.png: the final mean policy of $run returned every serve")
fi

# 3. the sweeps (docs/sweeps.md)
sweep() {  # name spec needs-lcm
    local name=$1 spec=$2 dir=runs/$1
    if [ -f "$dir/sweep.json" ] || [ "$make_missing" = 1 ]; then
        if [ "$3" = lcm ]; then
            scripts/netns_run.sh "$learner" sweep "$spec" --out "$dir" --local
        else
            "$learner" sweep "$spec" --out "$dir" --local
        fi
        cp "$dir/learning_curves.png" "$out/${name}_learning_curves.png"
        cp "$dir/final_vs_gamma.png" "$out/${name}_final_vs_gamma.png"
    else
        skipped+=("${name}_*.png: no $dir; make it with: learner sweep $spec --out $dir (or MAKE_MISSING=1)")
    fi
}
sweep sweep_toy config/sweeps/toy_gamma.toml nolcm
sweep sweep_wam config/sweeps/wam_gamma.toml lcm

# 4. the WAM experiment at three γ (docs/experiments.md)
if [ ! -f runs/wam_risk/summary.json ] && [ "$make_missing" = 1 ]; then
    scripts/netns_run.sh "$py" -m learner experiment wam-risk --return-task --out runs/wam_risk
fi
if [ -f runs/wam_risk/summary.json ]; then
    "$py" -c 'import json, sys; from pathlib import Path; from learner.experiments.wam_risk import _plots; d = Path(sys.argv[1]); _plots(json.loads((d / "summary.json").read_text()), d)' runs/wam_risk
    cp runs/wam_risk/landing.png "$out/wam_risk_landing.png"
    cp runs/wam_risk/speed.png "$out/wam_risk_speed.png"
else
    skipped+=("wam_risk_*.png: no runs/wam_risk; make it with: learner experiment wam-risk --return-task --out runs/wam_risk (or MAKE_MISSING=1)")
fi

echo "figures.sh: docs/figures/ drawn from $run ($(readlink -f "$run" | xargs basename))"
for s in "${skipped[@]+"${skipped[@]}"}"; do
    echo "figures.sh: skipped $s"
done
