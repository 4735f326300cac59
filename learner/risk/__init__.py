"""Risk of a batch of returns, the measures an update can optimise.

* `entropic`    J_γ = −(1/γ) log E[exp(−γR)] and its batch forms (seed paper eq. 1, 3);
* `measures`    the risk-measure interface ρ and CVaR, mean–variance beside the entropic one;
* `local_model` ρ near the policy mean through a local model of the samples' ρ_i.

Which of them the update sees (joint, system, local) is `learner.objective`.
"""
