"""``fiasco-sim scene render|export TASK``: look at a task's world, or export it as MJCF."""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import TYPE_CHECKING

from fiasco_sim.errors import FiascoError

if TYPE_CHECKING:
    from collections.abc import Sequence

    import numpy as np

    from fiasco_sim.experiment.task import Task
    from fiasco_sim.sim.robot_sim import RobotSim
    from fiasco_sim.world.scene import Scene


def add_parser(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = subparsers.add_parser(
        "scene",
        help="render or export a task's scene",
        description="Render a task's world from the robot's head camera or from "
        "above, or export it as MJCF with all its assets.",
    )
    sub = p.add_subparsers(dest="scene_command", metavar="SUBCOMMAND")
    sub.required = True

    r = sub.add_parser(
        "render",
        help="render the head or top view to a PNG",
        description="Render TASK's scene: the head camera from the robot's start pose "
        "(or a container's approach pose, or a given pose), or the top-down map.",
    )
    r.add_argument("task", metavar="TASK", help="task name in tasks/ or a path to a task file")
    r.add_argument("--view", choices=("head", "top"), default="head", help="camera (default: head)")
    r.add_argument(
        "--kind",
        choices=("rgb", "depth", "segmentation"),
        default="rgb",
        help="image kind (default: rgb; depth and segmentation are false-coloured)",
    )
    r.add_argument(
        "--size",
        default=None,
        metavar="WxH",
        help="image size in pixels (default: 640x480 head, 800x800 top)",
    )
    r.add_argument(
        "--out", default=None, metavar="FILE.png", help="output file (default: <task>_<view>.png)"
    )
    r.add_argument(
        "--container",
        type=int,
        default=None,
        metavar="N",
        help="head view: stand at container N's approach pose, looking at its items",
    )
    r.add_argument(
        "--back",
        type=float,
        default=0.0,
        metavar="METRES",
        help="with --container: step back this far from the approach pose (default: 0)",
    )
    r.add_argument(
        "--pose", default=None, metavar="X,Y,YAW", help="head view: robot pose (m, m, rad)"
    )
    r.add_argument(
        "--head",
        default=None,
        metavar="PAN,TILT",
        help="head angles in radians (tilt + looks down)",
    )
    r.add_argument("--seed", type=int, default=None, help="layout seed (default: the task's)")
    r.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a task setting (repeatable)",
    )
    r.add_argument(
        "--quality",
        choices=("fast", "video"),
        default="video",
        help="renderer settings (default: video, with multisampling)",
    )
    r.set_defaults(func=_render)

    e = sub.add_parser(
        "export",
        help="write the scene's MJCF and assets to a directory",
        description="Export TASK's scene as DIR/scene.xml plus its texture files; plain "
        "mujoco.MjModel.from_xml_path loads it.",
    )
    e.add_argument("task", metavar="TASK", help="task name in tasks/ or a path to a task file")
    e.add_argument("directory", metavar="DIR", help="output directory (created)")
    e.add_argument("--seed", type=int, default=None, help="layout seed (default: the task's)")
    e.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a task setting (repeatable)",
    )
    e.set_defaults(func=_export)


def parse_size(text: str) -> tuple[int, int]:
    """``"640x480"`` -> ``(640, 480)``; anything else is a one-line error."""
    parts = text.lower().split("x")
    try:
        w, h = (int(p) for p in parts)
    except ValueError as exc:
        raise FiascoError(f"--size must be WIDTHxHEIGHT, e.g. 640x480, got {text!r}") from exc
    if not (8 <= w <= 4096 and 8 <= h <= 4096):
        raise FiascoError(f"--size: width and height must be between 8 and 4096, got {text!r}")
    return w, h


def _floats(text: str, n: int, option: str) -> list[float]:
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError as exc:
        raise FiascoError(f"{option} expects {n} comma-separated numbers, got {text!r}") from exc
    if len(values) != n or not all(math.isfinite(v) for v in values):
        raise FiascoError(f"{option} expects {n} comma-separated finite numbers, got {text!r}")
    return values


def _build(args: argparse.Namespace) -> tuple[Task, Scene]:
    from fiasco_sim.config import as_overrides
    from fiasco_sim.experiment.task import load_task
    from fiasco_sim.world import build_scene

    if args.seed is not None and args.seed < 0:
        raise FiascoError(f"--seed must be >= 0, got {args.seed}")
    task = load_task(args.task, as_overrides(args.overrides))  # --set parsed once, here
    return task, build_scene(task.world, seed=args.seed)


def _false_colour(image: np.ndarray, kind: str) -> np.ndarray:
    """Depth as a grey ramp (near = bright), segmentation ids as stable pseudo-random colours."""
    import numpy as np

    if kind == "depth":
        finite = image[np.isfinite(image)]
        far = float(np.percentile(finite, 99)) if finite.size else 1.0
        grey = (255 * (1 - np.clip(image / max(far, 1e-6), 0, 1))).astype(np.uint8)
        return np.repeat(grey[..., None], 3, axis=2)
    ids = image.astype(np.int64) + 1
    colours = np.stack([(ids * 67) % 256, (ids * 151) % 256, (ids * 229) % 256], axis=-1).astype(
        np.uint8
    )
    colours[image < 0] = 0
    return colours


def _render(args: argparse.Namespace) -> int:
    from fiasco_sim.storage import atomic_path, check_output_file

    if args.view == "top" and (
        args.container is not None or args.pose is not None or args.head is not None
    ):
        raise FiascoError("--container, --pose and --head apply to the head view only")
    if args.container is not None and args.pose is not None:
        raise FiascoError("give either --container or --pose, not both")
    if not (math.isfinite(args.back) and 0 <= args.back <= 20):
        raise FiascoError(f"--back must be between 0 and 20 metres, got {args.back}")
    if args.back and args.container is None:
        raise FiascoError("--back applies with --container only")
    size = (
        parse_size(args.size) if args.size else ((640, 480) if args.view == "head" else (800, 800))
    )
    pose = _floats(args.pose, 3, "--pose") if args.pose else None
    head = _floats(args.head, 2, "--head") if args.head else None
    out = Path(args.out) if args.out else Path(f"{Path(str(args.task)).stem}_{args.view}.png")
    if out.suffix.lower() != ".png":
        raise FiascoError(f"--out must name a .png file, got {str(out)!r}")
    check_output_file(out, "--out")

    task, scene = _build(args)
    import imageio.v3 as iio

    from fiasco_sim.sim import RobotSim

    with RobotSim(scene, task.sim, seed=scene.seed) as sim:
        if args.view == "head":
            tilt = 0.0
            if args.container is not None:
                if not 0 <= args.container < len(scene.containers):
                    raise FiascoError(
                        f"--container must be in 0..{len(scene.containers) - 1}, got "
                        f"{args.container}"
                    )
                container = scene.containers[args.container]
                x, y, yaw = container.approach
                sim.set_pose(x - args.back * math.cos(yaw), y - args.back * math.sin(yaw), yaw)
                tilt = look_down_tilt(sim, container.position)
            elif pose is not None:
                sim.set_pose(*pose)
            if head is not None:
                sim.set_head(*head, instant=True)
            else:
                sim.set_head(0.0, tilt, instant=True)
            image = sim.render_head(*size, kind=args.kind, quality=args.quality)
        else:
            image = sim.render_top(*size, kind=args.kind, quality=args.quality)
    if args.kind != "rgb":
        image = _false_colour(image, args.kind)
    with atomic_path(out) as tmp:
        iio.imwrite(tmp, image, extension=".png")
    clutter = ""
    if scene.clutter is not None:
        clutter = (
            f"; clutter: {scene.clutter['misplaced_items']} misplaced items, "
            f"{scene.clutter['mixed_containers']} mixed containers, {scene.clutter['occluders']} "
            "occluders"
        )
    print(f"wrote {out} ({size[0]}x{size[1]}, {args.view} view, {args.kind}){clutter}")
    return 0


def look_down_tilt(sim: RobotSim, target: Sequence[float] | np.ndarray) -> float:
    """Head tilt (rad, + down) that centres the world point ``target`` in the head camera,
    for the robot's current pose (the head pivots 1.13 m above the floor)."""
    import numpy as np

    x, y, _ = sim.true_pose()
    head_z = float(sim.body_position("head")[2])
    distance = float(np.hypot(target[0] - x, target[1] - y))
    return math.atan2(head_z - float(target[2]), max(distance, 1e-6))


def _export(args: argparse.Namespace) -> int:
    from fiasco_sim.storage import check_output_dir

    directory = check_output_dir(args.directory, "DIR")
    _task, scene = _build(args)
    xml = scene.export(directory)

    import mujoco  # fiasco_sim.gl was imported by the scene builder above

    try:
        model = mujoco.MjModel.from_xml_path(str(xml))
    except ValueError as exc:
        raise FiascoError(f"exported scene does not load: {exc}") from exc
    print(
        f"wrote {xml}: {model.nbody} bodies, {model.ngeom} geoms, {model.ntex} textures, "
        f"{len(scene.items)} items in {len(scene.containers)} containers"
    )
    return 0
