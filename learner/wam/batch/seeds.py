"""The seed rules of a run: which generator samples an iteration's θ and which serve-noise
seed each rollout gets, so a resumed or extended run draws what an uninterrupted one would
(`learner train` draws by them, `learner check-store` verifies every stored seed)."""

from __future__ import annotations

import numpy as np

__all__ = ["sampling_rng", "noise_seed", "serve_seed", "sample_seed", "crn_seed"]


def sampling_rng(seed: int, iteration: int) -> np.random.Generator:
    """The generator that samples iteration `iteration`'s θ: one per iteration, so a
    resumed run draws what an uninterrupted one would."""
    return np.random.default_rng(np.random.SeedSequence([seed, iteration]))


def noise_seed(seed: int, sample_id: int) -> int:
    """Serve-noise seed of a sample: fixed by the run seed and the sample id, so a resent
    sample sees the same serve."""
    return int(np.random.SeedSequence([seed, sample_id]).generate_state(1, dtype=np.uint64)[0] >> np.uint64(1))


_KIND_CODE = {"train": 0, "eval_demo": 1, "eval_final": 2}


def serve_seed(seed: int, kind: str, iteration: int, index: int) -> int:
    """Serve-noise seed of a sample by its place in the run (runs since store schema 2,
    meta noise_seeds = "position"): a resumed or extended run gives each batch the serves
    an uninterrupted run would, and evaluation serves never repeat training ones."""
    ss = np.random.SeedSequence([seed, 1 + _KIND_CODE[kind], iteration, index])
    return int(ss.generate_state(1, dtype=np.uint64)[0] >> np.uint64(1))


def sample_seed(rule: str, seed: int, sample_id: int, kind: str, iteration: int, index: int) -> int:
    """The noise seed under a store's rule: "position" (serve_seed) or "sample_id" (noise_seed, older runs)."""
    return serve_seed(seed, kind, iteration, index) if rule == "position" else noise_seed(seed, sample_id)


def crn_seed(seed: int, iteration: int, k: int) -> int:
    """Noise seed of serve k of a system-risk iteration: the same for every θ_i of it,
    fixed by the run seed (a resumed run sees the same serves), distinct from the
    position seeds of serve_seed (its own first key, 7)."""
    ss = np.random.SeedSequence([seed, 7, iteration, k])
    return int(ss.generate_state(1, dtype=np.uint64)[0] >> np.uint64(1))
