"""The random streams of one command: one `SeedSequence` from ``--seed``, spawned by use.

Each entry point of the product (`run`, `chat`, `learn`, `sim`, `speech-eval`) builds one
`Streams` from its seed and hands each part its own stream, so adding a draw in one part never
shifts the draws of another, and no part derives a seed by arithmetic (``seed + 1``). The
experiments (`bench`) keep their own, older streams: their tables are the record of the paper's
figures and must not move.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, slots=True)
class Streams:
    """Named random streams spawned from one seed, in a fixed order (see `from_seed`)."""

    policy: np.random.SeedSequence
    """Dialog-policy solves. Each solve starts a fresh Generator from this seed, so the same
    knowledge gives the same policy however many solves came before it."""
    learner: np.random.Generator
    """R-Max's practice episodes: the first practice, then the idle sessions, one after the
    other (they never run at the same time)."""
    listener: np.random.Generator
    """The simulated person of recorded-audio runs: the requests it wants and the recordings it
    answers with."""
    grid: np.random.Generator
    """The grid simulator that drives legs in `run --sim grid`."""
    world: np.random.Generator
    """The pybullet world's walkers (`sim`)."""
    recordings: np.random.Generator
    """Noise mixed into synthesised recordings (`speech-eval --make-recordings`)."""

    @classmethod
    def from_seed(cls, seed: int) -> Streams:
        """Spawn every stream from ``SeedSequence(seed)``; `seed` must be non-negative."""
        policy, learner, listener, grid, world, recordings = np.random.SeedSequence(seed).spawn(6)
        return cls(policy=policy, learner=np.random.default_rng(learner),
                   listener=np.random.default_rng(listener), grid=np.random.default_rng(grid),
                   world=np.random.default_rng(world),
                   recordings=np.random.default_rng(recordings))
