"""Seeding: every random choice draws from a generator derived from the run's seed.

Streams are derived by name with :class:`numpy.random.SeedSequence`, so adding a new consumer
never shifts the numbers another consumer sees (e.g. the ``uniform`` ACS strategy has its own
stream, independent of the environment's).
"""

from __future__ import annotations

import hashlib

import numpy as np

SeedLike = int | np.random.Generator | np.random.SeedSequence | None


def _name_key(name: str) -> int:
    return int.from_bytes(hashlib.sha256(name.encode()).digest()[:8], "little")


def seed_sequence(seed: int | np.random.SeedSequence, *names: str | int) -> np.random.SeedSequence:
    """The SeedSequence of the stream ``names`` under ``seed`` (stable across runs and versions)."""
    base = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(int(seed))
    keys = [_name_key(n) if isinstance(n, str) else int(n) for n in names]
    return np.random.SeedSequence(
        entropy=base.entropy, spawn_key=tuple(base.spawn_key) + tuple(keys)
    )


def derive_rng(seed: int | np.random.SeedSequence, *names: str | int) -> np.random.Generator:
    """A generator for the named stream of ``seed``: ``derive_rng(7, "acs", "uniform")``."""
    return np.random.default_rng(seed_sequence(seed, *names))


def as_generator(random_state: SeedLike) -> np.random.Generator:
    """Turn an int / SeedSequence / Generator / None into a Generator (None: seed 0,
    deterministic)."""
    if isinstance(random_state, np.random.Generator):
        return random_state
    if random_state is None:
        return np.random.default_rng(0)
    if isinstance(random_state, np.random.SeedSequence):
        return np.random.default_rng(random_state)
    if isinstance(random_state, (int, np.integer)) and not isinstance(random_state, bool):
        if random_state < 0:
            from fiasco_sim.errors import FiascoError

            raise FiascoError(f"random_state must be a non-negative integer, got {random_state}")
        return np.random.default_rng(int(random_state))
    from fiasco_sim.errors import FiascoError

    raise FiascoError(
        "random_state must be an int, numpy Generator or SeedSequence, got "
        f"{type(random_state).__name__}"
    )
