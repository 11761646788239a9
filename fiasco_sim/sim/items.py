"""Items as the simulator sees them: which geoms and body belong to which item and class."""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from fiasco_sim.errors import FiascoError

if TYPE_CHECKING:
    import mujoco


@dataclass(frozen=True)
class SimItem:
    """One physical item of the scene.

    ``id`` is the item's identifier in the scene metadata, ``class_id`` its fine class,
    ``geom_ids`` the MuJoCo geoms that draw it (used to decode segmentation renders) and
    ``body_id`` its body (the world body once static bodies are fused).
    """

    id: int
    class_id: int
    class_name: str
    container: int | str | None
    body_id: int
    geom_ids: tuple[int, ...]


def _field(record: object, *names: str, default: object = None) -> Any:
    # the value has whatever type the record holds; the caller converts it
    for name in names:
        if isinstance(record, Mapping) and name in record:
            return record[name]
        if hasattr(record, name):
            # records are mappings or any object with these attribute names (ItemInfo, ...)
            return getattr(record, name)
    return default


def resolve_items(model: mujoco.MjModel, records: Iterable[object]) -> list[SimItem]:
    """Turn scene item metadata into :class:`SimItem` s with geom and body ids of ``model``.

    Each record (mapping or object) needs an ``id``, a class (``class_id`` / ``fine_id`` /
    ``label``) and geom names (``geom_names``) or a ``body`` name; unknown names are an error
    naming the item, never a silently unsegmentable item.
    """
    import mujoco

    items: list[SimItem] = []
    for index, record in enumerate(records):
        item_id = int(_field(record, "id", "item_id", default=index))
        class_id = _field(record, "class_id", "fine_id", "label", "fine_label")
        if class_id is None:
            raise FiascoError(f"scene item {item_id}: no class id in its metadata")
        class_name = str(_field(record, "class_name", "name", "fine_name", default=str(class_id)))
        container = _field(record, "container", "container_id", default=None)
        geom_names = list(_field(record, "geom_names", "geoms", default=()) or ())
        body_name = _field(record, "body_name", "body", default=None)
        geom_ids = []
        for name in geom_names:
            gid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, str(name))
            if gid < 0:
                raise FiascoError(f"scene item {item_id}: geom {name!r} is not in the model")
            geom_ids.append(gid)
        body_id = -1
        if body_name is not None:
            body_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, str(body_name))
            if body_id < 0 and not geom_ids:  # a fused static body is fine when geoms are named
                raise FiascoError(f"scene item {item_id}: body {body_name!r} is not in the model")
            if not geom_ids:
                geom_ids = [int(g) for g in np.nonzero(model.geom_bodyid == body_id)[0]]
        elif not geom_ids:
            raise FiascoError(f"scene item {item_id}: metadata names neither geoms nor a body")
        if body_id < 0:
            body_id = int(model.geom_bodyid[geom_ids[0]])
        if not geom_ids:
            raise FiascoError(f"scene item {item_id}: its body has no geoms")
        items.append(
            SimItem(
                id=item_id,
                class_id=int(class_id),
                class_name=class_name,
                container=container
                if container is None or isinstance(container, (int, str))
                else str(container),
                body_id=int(body_id),
                geom_ids=tuple(geom_ids),
            )
        )
    ids = [item.id for item in items]
    if len(set(ids)) != len(ids):
        raise FiascoError("scene items: item ids are not unique")
    return items


def geom_lookup(n_geoms: int, items: list[SimItem]) -> tuple[np.ndarray, np.ndarray]:
    """Per-geom arrays ``(item_id, class_id)``, -1 for geoms that belong to no item.

    Index ``n_geoms`` (one past the last geom) is -1 too, so a segmentation background of
    -1 can be looked up directly.
    """
    item_of_geom = np.full(n_geoms + 1, -1, dtype=np.int64)
    class_of_geom = np.full(n_geoms + 1, -1, dtype=np.int64)
    for item in items:
        item_of_geom[list(item.geom_ids)] = item.id
        class_of_geom[list(item.geom_ids)] = item.class_id
    return item_of_geom, class_of_geom
