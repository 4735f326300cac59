"""A finished run looked at and played: `learner show` (show), `learner export` (strike_file),
`learner export-store` (export), `learner play` (play, with its figures and browser view:
play_figures, view), the run's figures (run_figures) and the final evaluation (evaluate)."""
