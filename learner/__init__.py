"""Risk-sensitive policy search with the entropic risk measure.

J_γ(R) = −(1/γ) log E[exp(−γR)]: γ > 0 risk-averse, γ < 0 risk-seeking, γ → 0 the mean
(Nass, Belousov, Peters, "Entropic Risk Measure in Policy Search", IROS 2019).
"""

from importlib.metadata import PackageNotFoundError, version

try:  # set once, in pyproject.toml
    __version__ = version("wam-risk-learner")
except PackageNotFoundError:  # imported from a checkout that was never installed
    __version__ = "0+unknown"
