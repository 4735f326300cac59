"""`learner train` on a host without matplotlib (the HIL guest image, a lean robot PC):
the plots are skipped with a warning instead of crashing after the rollouts."""

from __future__ import annotations

import sys

from learner.wam.train import plots


def test_plots_are_skipped_without_matplotlib(monkeypatch, capsys, tmp_path):
    for name in [m for m in sys.modules if m == "matplotlib" or m.startswith("matplotlib.")]:
        monkeypatch.delitem(sys.modules, name)
    monkeypatch.setitem(sys.modules, "matplotlib", None)  # import matplotlib -> ImportError
    # store/task are not touched when there is nothing to draw with
    assert plots.draw_plots(tmp_path, None, None, {"gamma": 1.0, "algo": "reps"}) == {}
    assert "matplotlib is not installed; no plots written" in capsys.readouterr().err
    assert not list(tmp_path.iterdir())
