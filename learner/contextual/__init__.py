"""Contextual upper-level policies θ ~ N(W φ(c) + b, Σ) and their learners.

`policy.LinearGaussianPolicy`, `reps.ContextualREPS` (the dual with a context baseline,
NLopt), `risk_pg.ContextualRiskPG` (entropic risk per context or over the joint
distribution, plain or natural gradient), and `lq_task.ContextualLQTask`, a contextual task
whose risk-sensitive optimum is known in closed form (docs/algorithms.md, "Contextual
policies").
"""

from learner.contextual.lq_task import ContextualLQTask
from learner.contextual.policy import ContextFeatures, LinearGaussianPolicy
from learner.contextual.reps import ContextualREPS
from learner.contextual.risk_pg import ContextualRiskPG

__all__ = ["ContextFeatures", "LinearGaussianPolicy", "ContextualREPS", "ContextualRiskPG",
           "ContextualLQTask"]
