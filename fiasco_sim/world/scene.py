"""Scene builder: a task's world (layout, classes, textures, items, robot) composed with
``dm_control.mjcf``.

:func:`build_scene` is seeded: the same config and seed give the identical XML and assets.
The layout comes from its arena (:mod:`fiasco_sim.world.arenas`, looked up by
``world.layout``): floor plan, furniture, which class each container holds and how many
items; the builder adds what every layout shares (floor, lights, walls, paths, textures,
items, robot).
Items are static bodies (no joints) named ``item_NNNN`` with geoms ``item_NNNN_<part>``; the
scene metadata (:class:`ItemInfo`) lists each item's geom names, so segmentation maps a geom
to (item id, class). Items stand on or in furniture and never touch the robot, so their geoms
take part in no contact (``contype = conaffinity = 0``): they are drawn and seen by the range
scanner's rays (which ignore contact bits) exactly as before, but collision detection skips
them. World geoms (floor, walls, furniture, items) are in geom group 0; the
robot (``models/robot/robot.xml``, attached with the prefix ``robot/``) uses groups 1-2.
"""

# ruff: noqa: I001  (fiasco_sim.gl must be imported before mujoco)
from __future__ import annotations

import fiasco_sim.gl  # noqa: F401  (sets MUJOCO_GL before mujoco is imported)

import math
from dataclasses import asdict, dataclass, field
from pathlib import Path

import mujoco
import numpy as np
from fiasco_sim.arrays import Vector
from dm_control import mjcf

from fiasco_sim.errors import ConfigError, FiascoError, MissingResourceError
from fiasco_sim.geometry import wrap_angle
from fiasco_sim.seeding import derive_rng
from fiasco_sim.settings import MODELS_DIR
from fiasco_sim.storage import atomic_path
from fiasco_sim.world.arenas import make_arena
from fiasco_sim.world.catalog import Catalog, ItemClass, resolve_catalog
from fiasco_sim.world.config import WorldConfig
from fiasco_sim.world.layouts import Box, Building
from fiasco_sim.world.parts import WORLD_GROUP, add_box, add_geom, fmt
from fiasco_sim.world.placement import YAW_JITTER, footprint
from fiasco_sim.world.templates import item_template, load_template, wall_dims

ROBOT_MODEL = MODELS_DIR / "robot" / "robot.xml"
ROBOT_PREFIX = "robot/"


@dataclass(frozen=True)
class ItemInfo:
    """One physical item: ids, class, where it stands, what draws it, which texture it carries."""

    id: int
    fine_id: int
    class_name: str
    coarse_id: int
    coarse_name: str
    container: int
    body: str
    geom_names: tuple[str, ...]
    position: tuple[float, float, float]  # bottom centre, world frame
    yaw: float
    shape: str
    test: bool
    texture: str  # photo path relative to the dataset's dataset/ folder, or a procedural key


@dataclass(frozen=True)
class ContainerInfo:
    """A container (store cabinet or lab class patch) holding items of one class."""

    id: int
    name: str
    fine_id: int
    class_name: str
    coarse_id: int
    position: tuple[float, float, float]  # centre of the top surface
    yaw: float
    approach: tuple[float, float, float]  # robot pose (x, y, yaw) facing it
    building: int  # building (store) or table (lab) index
    items: tuple[int, ...]


@dataclass
class Scene:
    """A composed world: the MJCF model, its assets and what is where (metadata)."""

    mjcf_model: mjcf.RootElement
    config: WorldConfig
    seed: int
    layout: str
    classes: tuple[ItemClass, ...]
    items: tuple[ItemInfo, ...]
    containers: tuple[ContainerInfo, ...]
    buildings: tuple[Building, ...]
    walls: tuple[Box, ...]
    furniture: tuple[Box, ...]
    bounds: tuple[float, float, float, float]  # xmin, ymin, xmax, ymax of the free space
    start_pose: tuple[float, float, float]
    robot_prefix: str | None
    texture_source: str
    procedural: dict[str, object] | None = None  # generator args (n_classes, seed, families)
    clutter: dict[str, int] | None = None  # what world.clutter did (None: no clutter)
    _xml: str | None = field(default=None, repr=False)

    def to_xml(self) -> str:
        """The scene's MJCF text (asset files referenced by content-hashed names)."""
        if self._xml is None:
            self._xml = self.mjcf_model.to_xml_string()
        return self._xml

    def assets(self) -> dict[str, bytes]:
        """Asset files (textures, robot meshes) by the names the XML uses."""
        return self.mjcf_model.get_assets()

    def compile(self) -> mujoco.MjModel:
        """Compile to a ``mujoco.MjModel``."""
        try:
            return mujoco.MjModel.from_xml_string(self.to_xml(), self.assets())
        except ValueError as exc:
            raise FiascoError(f"scene does not compile: {exc}") from exc

    def export(self, directory: str | Path) -> Path:
        """Write ``scene.xml`` and every asset into ``directory``; plain mujoco loads the XML."""
        out = Path(directory)
        out.mkdir(parents=True, exist_ok=True)
        for name, data in self.assets().items():
            with atomic_path(out / name) as tmp:
                Path(tmp).write_bytes(data)
        with atomic_path(out / "scene.xml") as tmp:
            Path(tmp).write_text(self.to_xml(), encoding="utf-8")
        return out / "scene.xml"

    def item_of_geom(self, model: mujoco.MjModel) -> np.ndarray:
        """Per geom id of ``model``: the item id it draws, -1 for non-item geoms."""
        out = np.full(model.ngeom, -1, dtype=np.int64)
        for item in self.items:
            for name in item.geom_names:
                gid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, name)
                if gid < 0:
                    raise FiascoError(f"geom {name!r} of item {item.id} is not in the model")
                out[gid] = item.id
        return out

    def metadata(self) -> dict[str, object]:
        """JSON-friendly description of the scene (no MJCF)."""
        return {
            "layout": self.layout,
            "seed": self.seed,
            "texture_source": self.texture_source,
            "procedural": self.procedural,
            "bounds": list(self.bounds),
            "start_pose": list(self.start_pose),
            "robot_prefix": self.robot_prefix,
            "classes": [asdict(c) for c in self.classes],
            "items": [asdict(i) for i in self.items],
            "containers": [asdict(c) for c in self.containers],
            "buildings": [asdict(b) for b in self.buildings],
            "walls": [asdict(w) for w in self.walls],
            "furniture": [asdict(f) for f in self.furniture],
        }


# --------------------------------------------------------------------------- MJCF


def _xyz(values: Vector, digits: int | None = None) -> tuple[float, float, float]:
    """Three values as floats (rounded to ``digits`` when given)."""
    x, y, z = (float(v) if digits is None else round(float(v), digits) for v in values)
    return x, y, z


def _new_root(layout: str, bounds: tuple[float, float, float, float]) -> mjcf.RootElement:
    root = mjcf.RootElement(model=f"fiasco_{layout}")
    root.compiler.angle = "radian"
    root.option.integrator = "implicitfast"
    root.visual.quality.numslices = (
        8  # cheap spheres / cylinders for software rendering (videos may raise it)
    )
    root.visual.quality.numstacks = 5
    # ``global`` is a Python keyword, so MJCF's <visual><global> is reached by name
    visual_global = getattr(root.visual, "global")
    visual_global.offwidth = 1280
    visual_global.offheight = 960
    root.visual.headlight.ambient = [0.35, 0.35, 0.35]
    root.visual.headlight.diffuse = [0.5, 0.5, 0.5]
    span = max(bounds[2] - bounds[0], bounds[3] - bounds[1])
    root.statistic.extent = round(span, 3)
    root.statistic.center = [
        round((bounds[0] + bounds[2]) / 2, 3),
        round((bounds[1] + bounds[3]) / 2, 3),
        0.5,
    ]
    a = root.asset
    a.add(
        "texture",
        name="floor_tex",
        type="2d",
        builtin="checker",
        rgb1=[0.55, 0.55, 0.52],
        rgb2=[0.5, 0.5, 0.47],
        width=256,
        height=256,
    )
    a.add(
        "texture",
        name="sky",
        type="skybox",
        builtin="gradient",
        rgb1=[0.75, 0.82, 0.9],
        rgb2=[0.95, 0.95, 0.95],
        width=64,
        height=64,
    )
    a.add(
        "material",
        name="floor",
        texture="floor_tex",
        texrepeat=[1, 1],
        texuniform=True,
        reflectance=0,
    )
    wall_rgba = list(wall_dims().rgba)
    a.add("material", name="wall", rgba=wall_rgba)
    shelf = load_template("furniture", "shelf", "container").geom("cabinet")
    a.add("material", name="container", rgba=list(shelf.rgba))
    a.add("material", name="path", rgba=[0.72, 0.66, 0.55, 1])
    wb = root.worldbody
    # size[2] is the plane's render grid spacing: a fine grid over 40 m costs more than all
    # items together in software rendering, so keep it coarse.
    half = [
        round((bounds[2] - bounds[0]) / 2 + 2, 3),
        round((bounds[3] - bounds[1]) / 2 + 2, 3),
        2.0,
    ]
    wb.add(
        "geom",
        name="floor",
        type="plane",
        size=half,
        material="floor",
        group=WORLD_GROUP,
        pos=[round((bounds[0] + bounds[2]) / 2, 3), round((bounds[1] + bounds[3]) / 2, 3), 0],
    )
    wb.add(
        "light",
        name="sun",
        directional=True,
        pos=[0, 0, 10],
        dir=[0.3, 0.2, -1],
        castshadow=False,
        diffuse=[0.55, 0.55, 0.55],
    )
    return root


def _attach_robot(
    root: mjcf.RootElement, robot: str | Path | mjcf.RootElement, start: tuple[float, float, float]
) -> str:
    """Attach the robot at the origin (its planar joints are world x / y / yaw) and add a
    ``start`` keyframe with the base at the start pose."""
    if isinstance(robot, mjcf.RootElement):
        model = robot
    else:
        path = Path(robot)
        if not path.is_file():
            raise MissingResourceError(f"robot model not found: {path}")
        model = mjcf.from_path(str(path))
    model.model = ROBOT_PREFIX.rstrip("/")
    root.attach(model)
    joints = [j for j in model.find_all("joint") if j.tag != "freejoint"]
    qpos = [0.0] * len(joints)
    names = [j.name for j in joints]
    for value, joint in zip(start, ("base_x", "base_y", "base_yaw"), strict=True):
        if joint not in names:
            raise MissingResourceError(f"robot model has no joint {joint!r} (its planar base)")
        qpos[names.index(joint)] = float(value)
    root.keyframe.add("key", name="start", qpos=fmt(qpos))
    return ROBOT_PREFIX


def build_scene(
    config: WorldConfig,
    seed: int | None = None,
    *,
    robot: str | Path | mjcf.RootElement | None = None,
    catalog: Catalog | None = None,
) -> Scene:
    """Compose the world of ``config`` for ``seed`` (default: ``config.seed``).

    ``robot`` replaces ``models/robot/robot.xml`` (a path or an MJCF root); with
    ``config.robot = false`` there is none. ``catalog`` reuses a resolved class catalog.
    """
    seed = config.seed if seed is None else int(seed)
    if seed < 0:
        raise ConfigError(f"world.seed: must be >= 0, got {seed}")
    catalog = catalog or resolve_catalog(config)
    arena = make_arena(config, catalog)
    arena.regenerate(seed)
    start, bounds = arena.start, arena.bounds

    root = _new_root(arena.name, bounds)
    wb = root.worldbody
    for wall in arena.walls:
        add_box(wb, wall, "wall")
    for box in arena.decor:
        add_box(wb, box, "path", contype=0, conaffinity=0)
    arena.add_fixtures(root)

    # Textures: a few variants per class and split, only for classes present.
    classes = catalog.by_id()
    materials: dict[tuple[int, str], list[tuple[str, str]]] = {}

    def variants(fid: int, split: str) -> list[tuple[str, str]]:
        key = (fid, split)
        if key not in materials:
            out = []
            for k, tex in enumerate(catalog.textures(fid, split, seed)):
                name = f"c{fid:03d}_{split}{k}"
                root.asset.add("texture", name=name, type="2d", file=mjcf.Asset(tex.png, ".png"))
                root.asset.add("material", name=name, texture=name, specular=0.2, shininess=0.2)
                out.append((name, tex.source))
            materials[key] = out
        return materials[key]

    item_rng = derive_rng(seed, "world", "items")
    plan = None
    if config.clutter.active:  # its own stream: without clutter every other draw is as before
        from fiasco_sim.world.clutter import plan_clutter

        plan = plan_clutter(
            config.clutter, arena.labels, arena.counts, derive_rng(seed, "world", "clutter")
        )
    items: list[ItemInfo] = []
    containers: list[ContainerInfo] = []
    for cid, (place, fid, n) in enumerate(
        zip(arena.places, arena.labels, arena.counts, strict=True)
    ):
        cls = classes[fid]
        item_fids = plan.item_classes[cid] if plan is not None else [fid] * n
        cell = footprint(cls, config.size_jitter)
        if (
            plan is not None and len(set(item_fids)) > 1
        ):  # the largest footprint of the classes it holds
            cells_of = [footprint(classes[f], config.size_jitter) for f in sorted(set(item_fids))]
            cell = (max(x for x, _ in cells_of), max(y for _, y in cells_of))
        try:
            cells, turned = arena.item_cells(n, place, cell, cls)
        except (
            ConfigError
        ):  # the largest cell does not fit n times: the container's own class's cell
            cells, turned = arena.item_cells(n, place, footprint(cls, config.size_jitter), cls)
        n_test = int(math.floor(n * config.test_fraction + 0.5))  # round half up
        test_set = (
            set(int(i) for i in item_rng.choice(n, size=n_test, replace=False)) if n_test else set()
        )
        c, s = math.cos(place.yaw), math.sin(place.yaw)
        ids = []
        for k, (lx, ly) in enumerate(cells):
            item_fid = item_fids[k]
            item_cls = classes[item_fid]
            template = item_template(item_cls.shape)
            ext = template.extent()
            yaw_jitter = YAW_JITTER * float(min(ext[0], ext[1]) / max(ext[0], ext[1])) ** 2
            item_id = len(items)
            test = k in test_set
            options = variants(item_fid, "test" if test else "train")
            name_mat, source = options[int(item_rng.integers(len(options)))]
            scale = item_cls.scale * (
                1.0 + float(item_rng.uniform(-config.size_jitter, config.size_jitter))
            )
            yaw = wrap_angle(
                place.yaw
                + (math.pi / 2 if turned else 0.0)
                + float(item_rng.uniform(-yaw_jitter, yaw_jitter))
            )
            pos = (
                place.center[0] + c * lx - s * ly,
                place.center[1] + s * lx + c * ly,
                place.center[2] + 0.0005,
            )
            body_name = f"item_{item_id:04d}"
            body = wb.add("body", name=body_name, pos=fmt(pos), euler=[0, 0, round(yaw, 6)])
            geom_names = []
            for g in template.geoms:
                gname = f"{body_name}_{g.name}"
                add_geom(
                    body, g, gname, scale, name_mat if g.name == "body" else None, contacts=False
                )
                geom_names.append(gname)
            items.append(
                ItemInfo(
                    item_id,
                    item_fid,
                    item_cls.name,
                    item_cls.coarse_id,
                    item_cls.coarse_name,
                    cid,
                    body_name,
                    tuple(geom_names),
                    _xyz(pos, 6),
                    round(yaw, 6),
                    item_cls.shape,
                    test,
                    source,
                )
            )
            ids.append(item_id)
        occluder = plan.occluders[cid] if plan is not None else None
        if (
            occluder is not None
        ):  # a board along the front edge (local -y), hiding part of the items
            lx, ly = occluder.offset * place.half[0], -place.half[1] - 0.006
            wb.add(
                "geom",
                name=f"occluder_{cid:03d}",
                type="box",
                size=fmt([occluder.half_length * place.half[0], 0.005, occluder.height / 2]),
                pos=fmt(
                    [
                        place.center[0] + c * lx - s * ly,
                        place.center[1] + s * lx + c * ly,
                        place.center[2] + occluder.height / 2,
                    ]
                ),
                euler=[0, 0, round(place.yaw, 6)],
                rgba=[0.55, 0.4, 0.25, 1],
                contype=0,
                conaffinity=0,
                group=WORLD_GROUP,
            )
        containers.append(
            ContainerInfo(
                cid,
                f"container_{cid:03d}",
                fid,
                cls.name,
                cls.coarse_id,
                _xyz(place.center, 6),
                round(place.yaw, 6),
                _xyz(place.approach, 6),
                place.group,
                tuple(ids),
            )
        )

    prefix = None
    if config.robot:
        prefix = _attach_robot(root, robot if robot is not None else ROBOT_MODEL, start)
    proc = None
    if catalog.procedural is not None:
        gen = catalog.procedural
        proc = {"n_classes": gen.n_classes, "seed": gen.seed, "families": list(gen.families)}
    return Scene(
        mjcf_model=root,
        config=config,
        seed=seed,
        layout=arena.name,
        classes=tuple(sorted(catalog.classes, key=lambda c: c.fine_id)),
        items=tuple(items),
        containers=tuple(containers),
        buildings=tuple(arena.buildings),
        walls=tuple(arena.walls),
        furniture=tuple(arena.furniture),
        bounds=bounds,
        start_pose=_xyz(start),
        robot_prefix=prefix,
        texture_source=catalog.source,
        procedural=proc,
        clutter=plan.summary() if plan is not None else None,
    )
