"""The WAM badminton return, one subpackage per concern, each using only those listed before
it: strike (arm, shuttle, task files, θ ↔ DMP, demonstration), config (`learner train`'s
input checked), batch (seed rules, the batch under the risk estimator), store (the run
store and what is read from it), pool (controllers over LCM), play (a finished run shown,
exported and played), train (`learner train`); msg_auth (the lab key) stands apart."""
