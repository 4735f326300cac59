"""The learner's side of the controllers over LCM: the worker pool (workers, joining
supervisor: processes and heartbeats, and dispatch: jobs, results, retries), `learner
reactivate` (command) and `learner observe --operator` (observer)."""
