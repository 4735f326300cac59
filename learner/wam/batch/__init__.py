"""A training batch: the θ and serve-noise seed rules (seeds) and its layout and update
under the run's risk estimator (risk_batch)."""
