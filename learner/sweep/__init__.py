"""`learner sweep` and `learner compare`: grids of training runs, on Ray or one after another,
and their aggregate over seeds (docs/sweeps.md)."""
