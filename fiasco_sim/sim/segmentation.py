"""Segmentation index: which item and class each geom of the scene draws.

A segmentation render (:meth:`fiasco_sim.sim.RobotSim.render_head` with
``kind="segmentation"``) is a ``(h, w)`` int32 array of MuJoCo geom ids, -1 for background.
:class:`SegmentationIndex` maps it to item ids and class ids through two per-geom tables
built once from the scene's item metadata.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import TYPE_CHECKING

import numpy as np

from fiasco_sim.errors import FiascoError
from fiasco_sim.sim.items import SimItem, geom_lookup, resolve_items

if TYPE_CHECKING:
    import mujoco


class SegmentationIndex:
    """Items of a model and the geom -> (item, class) tables that decode segmentation renders.

    Public handles: ``items`` (:class:`~fiasco_sim.sim.items.SimItem`, in metadata order),
    :attr:`item_of_geom` / :attr:`class_of_geom` (read-only int64 tables of ``n_geoms + 1``
    entries, -1 for geoms of no item and for the background index ``n_geoms``),
    :attr:`main_geoms` (each item's first geom, in ``items`` order) and :attr:`item_geom`
    (boolean mask over geoms that draw an item).
    """

    def __init__(self, model: mujoco.MjModel, records: Iterable[object]) -> None:
        self.n_geoms = int(model.ngeom)
        self.items: list[SimItem] = resolve_items(model, records)
        item_of_geom, class_of_geom = geom_lookup(self.n_geoms, self.items)
        item_of_geom.flags.writeable = False
        class_of_geom.flags.writeable = False
        self._item_of_geom, self._class_of_geom = item_of_geom, class_of_geom
        self._index = {item.id: i for i, item in enumerate(self.items)}
        self._main = np.array([item.geom_ids[0] for item in self.items], dtype=np.int64)
        self._main.flags.writeable = False

    @property
    def item_of_geom(self) -> np.ndarray:
        """Per geom id (and the background index ``n_geoms``): the item id it draws, or -1."""
        return self._item_of_geom

    @property
    def class_of_geom(self) -> np.ndarray:
        """Per geom id (and the background index ``n_geoms``): the class id it draws, or -1."""
        return self._class_of_geom

    @property
    def main_geoms(self) -> np.ndarray:
        """Geom id of each item's main (first) geom, in ``items`` order."""
        return self._main

    @property
    def item_geom(self) -> np.ndarray:
        """Boolean mask over the model's geoms: True where the geom draws an item."""
        return self._item_of_geom[:-1] >= 0

    def item(self, item_id: int) -> SimItem:
        """The item with id ``item_id``."""
        try:
            return self.items[self._index[int(item_id)]]
        except KeyError as exc:
            raise FiascoError(f"no item with id {item_id} in the scene") from exc

    def check(self, seg: np.ndarray) -> np.ndarray:
        """``seg`` as an array, after checking it is a segmentation render of this model."""
        seg = np.asarray(seg)
        if seg.ndim != 2 or not np.issubdtype(seg.dtype, np.integer):
            raise FiascoError(
                f"expected a (h, w) integer segmentation render, got {seg.dtype} {seg.shape}"
            )
        if seg.size and seg.max() >= self.n_geoms:
            raise FiascoError("segmentation holds geom ids this scene does not have")
        return seg

    def item_mask(self, seg: np.ndarray) -> np.ndarray:
        """Item ids (int64, -1 for no item) of a segmentation render."""
        seg = self.check(seg)
        return self._item_of_geom[np.where(seg < 0, self.n_geoms, seg)]

    def class_mask(self, seg: np.ndarray) -> np.ndarray:
        """Class ids (int64, -1 for no item) of a segmentation render."""
        seg = self.check(seg)
        return self._class_of_geom[np.where(seg < 0, self.n_geoms, seg)]

    def item_at_pixel(self, seg: np.ndarray, u: int, v: int) -> tuple[int, int] | None:
        """``(item id, class id)`` seen at column ``u``, row ``v`` of a segmentation, or None."""
        seg = self.check(seg)
        h, w = seg.shape
        if not (0 <= int(u) < w and 0 <= int(v) < h):
            raise FiascoError(f"pixel ({u}, {v}) is outside the {w}x{h} image")
        geom = int(seg[int(v), int(u)])
        if geom < 0:
            return None
        item = int(self._item_of_geom[geom])
        return None if item < 0 else (item, int(self._class_of_geom[geom]))

    def visible_items(self, seg: np.ndarray, min_pixels: int = 1) -> dict[int, int]:
        """``{item id: pixel count}`` of items with at least ``min_pixels`` pixels in ``seg``."""
        ids = self.item_mask(seg)
        values, counts = np.unique(ids[ids >= 0], return_counts=True)
        return {int(i): int(c) for i, c in zip(values, counts, strict=True) if c >= min_pixels}
