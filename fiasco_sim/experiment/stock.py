"""How a drawn stock is shared among the class patches of one scene container
(``protocol.stock_split``).

The interval protocol collects per *container*: one patch of same-class items
(:mod:`fiasco_sim.experiment.environment`). In a world without clutter every scene container
holds one patch, so the two splits are the same draws. With clutter a scene container may hold
several patches (a mixed container's classes, a misplaced item), and ``none`` gives each patch its
own 5–9 count, so a cluttered store offers more examples than a clean one (a single misplaced item
is worth a whole container's stock). ``by_items`` draws one count per scene container and splits it
among its patches in proportion to their items: the store offers the clean store's examples, and
clutter changes only what they are.
"""

from __future__ import annotations

import numpy as np

from fiasco_sim.errors import FiascoError


def split_by_items(
    totals: np.ndarray, unit_of_patch: np.ndarray, items_of_patch: np.ndarray
) -> np.ndarray:
    """Per patch its share of its unit's ``totals[unit]`` in proportion to its items (largest
    remainder; equal remainders go to the earlier patch). The shares of a unit sum to its total."""
    totals = np.asarray(totals, dtype=np.int64)
    unit = np.asarray(unit_of_patch, dtype=np.int64)
    items = np.asarray(items_of_patch, dtype=np.int64)
    if unit.shape != items.shape or unit.ndim != 1:
        raise FiascoError("split_by_items needs one unit and one item count per patch")
    if unit.size and (unit.min() < 0 or unit.max() >= len(totals)):
        raise FiascoError("split_by_items: a patch names a unit outside totals")
    if (items < 1).any() or (totals < 0).any():
        raise FiascoError("split_by_items needs item counts >= 1 and totals >= 0")
    out = np.zeros(unit.shape, dtype=np.int64)
    for u in np.unique(unit):
        patches = np.flatnonzero(unit == u)
        exact = totals[u] * items[patches] / items[patches].sum()
        share = np.floor(exact).astype(np.int64)
        left = int(totals[u] - share.sum())
        order = np.argsort(-(exact - share), kind="stable")
        share[order[:left]] += 1
        out[patches] = share
    return out
