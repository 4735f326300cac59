"""`learner train`'s input: flags and task-config keys checked (settings, task_file,
algo_flags, usage), the config hash runs and controllers are matched by (config_hash)."""
