"""Clutter (``[world.clutter]``): misplaced items, mixed containers, occluders on the shelves.

Plain seeded choices (no MuJoCo): :func:`plan_clutter` decides, from its own stream of the world
seed (``derive_rng(seed, "world", "clutter")``, drawn only when clutter is asked for, so a world
without clutter is the identical world of before), which class each item of each container has
and which containers get a partial occluder. The scene builder then lays the items out as
usual, with the largest footprint of a container's classes as its cell size.

Order of the draws: mixed containers (which, how many classes, which others), then misplaced
items (which, from which other container's class), then occluders (which, how long, where).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from fiasco_sim.world.config import ClutterConfig

#: the share of the front edge an occluder covers is uniform in this range
OCCLUDER_LENGTH = (0.4, 0.8)


@dataclass(frozen=True)
class Occluder:
    """A board along a container's front edge: centre along the edge and half length, both as
    fractions of the usable half length (local x), and its height (m)."""

    offset: float
    half_length: float
    height: float


@dataclass
class ClutterPlan:
    """Per container: the fine class id of each item, and its occluder (or None)."""

    item_classes: list[list[int]]
    occluders: list[Occluder | None]
    mixed: list[int] = field(default_factory=list)
    misplaced: int = 0

    def summary(self) -> dict[str, int]:
        """Counts for the scene's description (``fiasco-sim scene render`` prints them)."""
        return {
            "mixed_containers": len(self.mixed),
            "misplaced_items": int(self.misplaced),
            "occluders": sum(o is not None for o in self.occluders),
        }


def plan_clutter(
    config: ClutterConfig, labels: list[int], counts: list[int], rng: np.random.Generator
) -> ClutterPlan:
    """The clutter of containers with classes ``labels`` and item counts ``counts``."""
    n = len(labels)
    item_classes = [[int(lab)] * int(cnt) for lab, cnt in zip(labels, counts, strict=True)]
    present = sorted(set(int(x) for x in labels))
    mixed: list[int] = []
    if config.mixed > 0 and len(present) > 1:
        lo, hi = config.mixed_classes
        for c in sorted(
            int(i) for i in rng.choice(n, size=int(round(config.mixed * n)), replace=False)
        ):
            k = min(int(rng.integers(lo, hi + 1)), int(counts[c]), len(present))
            if k < 2:
                continue
            others = [p for p in present if p != labels[c]]
            classes = [
                int(labels[c]),
                *(int(x) for x in rng.choice(others, size=k - 1, replace=False)),
            ]
            item_classes[c] = [classes[i % k] for i in range(int(counts[c]))]
            mixed.append(c)
    misplaced = 0
    total = int(sum(counts))
    if config.misplaced > 0 and len(present) > 1:
        starts = np.cumsum([0, *counts])
        for flat in sorted(
            int(i)
            for i in rng.choice(total, size=int(round(config.misplaced * total)), replace=False)
        ):
            c = int(np.searchsorted(starts, flat, side="right") - 1)
            k = flat - int(starts[c])
            donors = [d for d in range(n) if labels[d] != item_classes[c][k]]
            item_classes[c][k] = int(labels[donors[int(rng.integers(len(donors)))]])
            misplaced += 1
    occluders: list[Occluder | None] = [None] * n
    if config.occluders > 0:
        for c in sorted(
            int(i) for i in rng.choice(n, size=int(round(config.occluders * n)), replace=False)
        ):
            share = float(rng.uniform(*OCCLUDER_LENGTH))  # of the edge's length
            offset = float(rng.uniform(-(1 - share), 1 - share))
            occluders[c] = Occluder(offset, share, float(config.occluder_height))
    return ClutterPlan(item_classes, occluders, mixed, misplaced)
