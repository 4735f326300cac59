"""The strike and what it is planned from: the arm and racket (kinematics), the shuttle's
flight (flight), the task files (task_config), θ ↔ DMP (strike, theta_speed) and the
demonstration (demo)."""
