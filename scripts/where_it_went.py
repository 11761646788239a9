#!/usr/bin/env python
"""Where the robot drove in one interval-protocol run, and where the classes it never got stand.

    .venv/bin/python scripts/where_it_went.py TASK [--set KEY=VALUE ...] --out DIR

Runs one episode of TASK (``--set`` as for ``fiasco-sim run``) and writes to DIR:
``path.csv`` (the robot's true pose once per simulated second: t, x, y, interval, and what
drove it then: the command's state, the field's target container, the target's room, the
class the field read there, whether that is the container's true class, the read class's
quartile in the interval's ACS ordering, 1 = most wanted, and how many of the step's field
sources pull, per room: ``room 0:3;hall:1``),
``collections.csv`` (every collection: t, container, class, examples), ``rooms.csv`` (per
interval the share of its time in each room of the layout, or the hall between them) and
``map.png`` (walls and furniture; the path coloured by time; every item of a class never
collected marked). The episode is unchanged (the steps are read, not altered); the run's
average incremental accuracy and classes are printed to check them against the sweep's record.
It answers where a strategy spends an hour when its classes stop growing (a trap in space, or
the classes it wants out of reach), which the record's counts alone cannot.
"""

from __future__ import annotations

import argparse
import sys
from collections import Counter, defaultdict
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from fiasco_sim.experiment.assembly import ResolvedRun
    from fiasco_sim.world.scene import Scene


@dataclass
class Trace:
    """One traced episode: its record, the sampled path, every collection and the scene."""

    record: dict
    path: list[dict[str, float | int]]
    collections: list[dict[str, float | int | str]]
    scene: Scene


def trace(resolved: ResolvedRun) -> Trace:
    """Run ``resolved`` with :meth:`IntervalRun.advance` wrapped to sample the true pose once
    per simulated second and note every collection (the episode itself is not touched)."""
    from fiasco_sim.experiment import interval as interval_module
    from fiasco_sim.experiment.runner import run_episode

    path: list[dict[str, float | int]] = []
    collections: list[dict[str, float | int | str]] = []
    scenes: list[Scene] = []  # the episode's own scene, taken at its first step
    advance = interval_module.IntervalRun.advance
    observe = interval_module.IntervalRun.observe
    views: list[object] = []  # the current step's sensing (its field sources)

    def observed(self: interval_module.IntervalRun):  # type: ignore[no-untyped-def]
        view = observe(self)
        views[:] = [view]
        return view

    def traced(self: interval_module.IntervalRun, command, diag=None):  # type: ignore[no-untyped-def]
        interval = self.interval
        drove = drove_to(self, diag)  # read before the step can end the interval
        pulling = pulling_sources(self, views[0]) if views else np.zeros(0, dtype=np.int64)
        outcome = advance(self, command, diag)
        env = self.ep.env
        if not scenes and env.scene is not None:
            scenes.append(env.scene)
        t = float(env.time)
        if not path or t - float(path[-1]["t"]) >= 1.0 - 1e-9:
            x, y = env.true_pose()[:2]
            sample = {"t": t, "x": float(x), "y": float(y), "interval": interval}
            if drove["target"] != "":
                drove["target_room"] = room_of(scenes[0], *self.positions[int(drove["target"])][:2])
            rooms = Counter(room_of(scenes[0], *self.positions[c][:2]) for c in pulling)
            drove["pulls"] = ";".join(f"{r}:{n}" for r, n in sorted(rooms.items()))
            path.append(sample | drove)
        collections.extend(
            {
                "t": t,
                "container": c.container,
                "class": self.ep.class_name(c.class_id),
                "examples": c.n,
            }
            for c in outcome.collections
        )
        return outcome

    interval_module.IntervalRun.advance = traced  # type: ignore[method-assign]
    interval_module.IntervalRun.observe = observed  # type: ignore[method-assign]
    try:
        record = run_episode(resolved)
    finally:
        interval_module.IntervalRun.advance = advance  # type: ignore[method-assign]
        interval_module.IntervalRun.observe = observe  # type: ignore[method-assign]
    if not scenes:
        raise RuntimeError("the episode ran no step in a scene")
    return Trace(dict(record), path, collections, scenes[0])


#: the columns of ``path.csv``
PATH_COLUMNS = [
    "t", "x", "y", "interval", "state", "target", "target_room", "read_class", "read_right",
    "read_quartile", "pulls",
]  # fmt: skip


def pulling_sources(run, view) -> np.ndarray:  # type: ignore[no-untyped-def]
    """The containers among the step's field sources whose read class has an attracting
    (negative) force in the navigation's force table under the current ordering."""
    from fiasco_sim.navigation.potential_field import quartile_forces

    forces = quartile_forces(run.ordering, run.ep.navigation.force_table)
    pull = np.array([forces.get(int(k), 0.0) < 0 for k in view.classes], dtype=bool)
    return np.asarray(view.visible, dtype=np.int64)[pull] if pull.size else np.zeros(0, np.int64)


def drove_to(run, diag) -> dict[str, object]:  # type: ignore[no-untyped-def]
    """The step's command state and, when the field had a target, the target container, the
    class the field read there (the true class with the oracle field, the believed one with
    the detected field), whether that is right and its quartile (1..4) in the ordering the
    step is driven by; empty strings where there is no target (``target_room`` is filled in
    by the caller, which has the scene)."""
    from fiasco_sim.navigation.potential_field import quartile_of_rank

    row: dict[str, object] = {
        "state": "" if diag is None else str(diag.state), "target": "", "target_room": "",
        "read_class": "", "read_right": "", "read_quartile": "",
    }  # fmt: skip
    if diag is None or diag.target_id is None or not 0 <= diag.target_id < len(run.classes):
        return row
    c = int(diag.target_id)
    field = run.perception
    read = int(run.classes[c] if field is None else field.field_classes()[c])
    right = bool(read == run.classes[c] if field is None else field.right(np.array([c]))[0])
    order = run.ordering
    rank = np.flatnonzero(np.asarray(order) == read)
    row.update(
        target=c,
        read_class=run.ep.class_name(read),
        read_right=int(right),
        read_quartile=int(quartile_of_rank(len(order))[rank[0]]) + 1 if rank.size else "",
    )
    return row


def room_of(scene: Scene, x: float, y: float) -> str:
    """``room N`` when (x, y) is inside building N of the layout (a store's room, a lab's
    room), else ``hall`` (the space between them)."""
    for b in scene.buildings:
        c, s = np.cos(b.yaw), np.sin(b.yaw)
        dx, dy = x - b.center[0], y - b.center[1]
        if abs(c * dx + s * dy) <= b.half[0] and abs(-s * dx + c * dy) <= b.half[1]:
            return f"room {b.id}"
    return "hall"


def room_shares(scene: Scene, path: list[dict[str, float | int]]) -> list[dict[str, object]]:
    """Per interval and room, the share of the interval's path samples spent there."""
    counts: dict[int, Counter[str]] = defaultdict(Counter)
    for p in path:
        counts[int(p["interval"])][room_of(scene, float(p["x"]), float(p["y"]))] += 1
    return [
        {"interval": k, "room": room, "share": n / sum(c.values())}
        for k, c in sorted(counts.items())
        for room, n in sorted(c.items())
    ]


def write(resolved: ResolvedRun, got: Trace, out: Path) -> str:
    """``path.csv``, ``collections.csv``, ``rooms.csv`` and ``map.png`` of ``got`` into
    ``out``; returns the map's title and where the classes never collected stand."""
    from fiasco_sim.storage import atomic_path, write_csv

    collected = {str(c["class"]) for c in got.collections}
    out.mkdir(parents=True, exist_ok=True)
    write_csv(out / "path.csv", got.path, PATH_COLUMNS)
    write_csv(out / "collections.csv", got.collections, ["t", "container", "class", "examples"])
    write_csv(out / "rooms.csv", room_shares(got.scene, got.path), ["interval", "room", "share"])
    never = [it for it in got.scene.items if it.class_name not in collected]
    where = Counter(room_of(got.scene, *it.position[:2]) for it in never)
    title = (
        f"{resolved.learner.learner} / {resolved.learner.acs}, {resolved.protocol.perception} "
        f"field, seed {resolved.seed}: {len(collected)} classes collected, "
        f"{len({it.class_name for it in never})} never ({len(never)} items, x)"
    )
    path = np.array([[p["t"], p["x"], p["y"]] for p in got.path])
    with atomic_path(out / "map.png") as tmp:
        draw_map(got.scene, path, never, title, tmp)
    if where:
        title += "; their items: " + ", ".join(f"{r} {n}" for r, n in sorted(where.items()))
    return title


def run(task: str, overrides: list[str], out: Path) -> int:
    from fiasco_sim.errors import FiascoError
    from fiasco_sim.experiment.runner import resolve

    try:
        resolved = resolve(task, overrides)
    except FiascoError as exc:
        print(f"where_it_went: error: {exc}", file=sys.stderr)
        return 2
    if resolved.protocol.protocol != "interval":
        print("where_it_went: error: needs the interval protocol", file=sys.stderr)
        return 2
    got = trace(resolved)
    title = write(resolved, got, out)
    print(
        f"{title}; average incremental accuracy "
        f"{got.record['average_incremental_accuracy']:.6f}, record's classes "
        f"{got.record['extra']['classes_collected']} -> {out}"
    )
    return 0


def draw_map(scene, path: np.ndarray, never: list, title: str, dest: Path) -> None:  # type: ignore[no-untyped-def]
    """Walls and furniture as grey boxes, the path coloured by simulated minute, ``never``'s
    items as red crosses."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import LineCollection
    from matplotlib.patches import Rectangle
    from matplotlib.transforms import Affine2D

    fig, ax = plt.subplots(figsize=(8, 8), dpi=100)
    for box in list(scene.walls) + list(scene.furniture):
        (cx, cy, _), (hx, hy, _) = box.center, box.half
        patch = Rectangle(
            (cx - hx, cy - hy), 2 * hx, 2 * hy, color="0.6" if box.kind == "wall" else "0.85"
        )
        patch.set_transform(Affine2D().rotate_around(cx, cy, box.yaw) + ax.transData)
        ax.add_patch(patch)
    if len(path) > 1:
        xy = path[:, 1:3]
        segments = np.stack([xy[:-1], xy[1:]], axis=1)
        lines = LineCollection(segments, cmap="viridis", linewidth=0.8)
        lines.set_array(path[1:, 0] / 60.0)
        ax.add_collection(lines)
        fig.colorbar(lines, ax=ax, fraction=0.04, label="simulated minute")
        ax.plot(*xy[0], "k^", markersize=9, label="start")
    if never:
        pts = np.array([it.position[:2] for it in never])
        ax.plot(pts[:, 0], pts[:, 1], "rx", markersize=4, label="item of a class never collected")
    xmin, ymin, xmax, ymax = scene.bounds
    ax.set_xlim(xmin - 1, xmax + 1)
    ax.set_ylim(ymin - 1, ymax + 1)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(title, fontsize=9)
    ax.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    fig.savefig(dest, format="png")
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("task")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE")
    p.add_argument("--out", type=Path, required=True)
    a = p.parse_args(argv)
    return run(a.task, a.overrides, a.out)


if __name__ == "__main__":
    raise SystemExit(main())
