"""The WAM badminton task: θ ↔ strike mapping and demonstration (task), controller
worker pool over LCM (workers), SQLite run store (store), training loop and CLI (train)."""
