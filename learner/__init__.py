"""Risk-sensitive policy search with the entropic risk measure.

J_γ(R) = −(1/γ) log E[exp(−γR)]: γ > 0 risk-averse, γ < 0 risk-seeking, γ → 0 the mean
(Nass, Belousov, Peters, "Entropic Risk Measure in Policy Search", IROS 2019).
"""

__version__ = "0.1.0"
