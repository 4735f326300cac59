"""What a run records: the SQLite run store (store), its structure check (store_verify),
its counts and replayed updates (store_check), the statistics and summary read from it
(summary), and the run's LCM and TensorBoard logs (lcm_log, tensorboard_log)."""
