"""`learner train` by concern: the checks and store preparation (prepare), resuming a run
(resume), the runner of batches on the pool (runner), the loop (loop), the figures
(plots), the CLI (cli); the arm as a black box for other optimisers (ask_tell, gym_env)."""
