#!/usr/bin/env python
"""Benchmark: episode wall time as a multiple of simulated time (dataset and camera mode).

Runs full interval episodes (30 x 120 s by default) and reports, per mode, the median over
``--repeats`` runs of the episode's wall time (setup — feature banks, D calibration, scene
build — is reported separately: it is cached or paid once per run) and the speed-up
``simulated seconds / episode wall seconds``. Targets on 2 cores: dataset mode >= 100x,
camera mode >= 10x. The machine this runs on may be shared: say so next to the figures.

    .venv/bin/python scripts/bench_episode.py                       # both modes
    .venv/bin/python scripts/bench_episode.py --modes dataset --repeats 3
    .venv/bin/python scripts/bench_episode.py --set sim.timestep=0.02 --set sim.control_period=0.1
    .venv/bin/python scripts/bench_episode.py --modes dataset --repeats 1 --breakdown

``--breakdown`` shows where the time goes: it times the episode's parts (learner update and
evaluation, navigator, physics, range scan, ...) with a clock around each call — a few percent
of overhead, far less than a profiler's — and prints each part's share of the episode (median
run).
"""

from __future__ import annotations

import argparse
import collections
import functools
import importlib
import statistics
import sys
import time

from fiasco_sim.errors import FiascoError

# (label, module, qualified name, label of the part it runs inside or None)
PARTS = (
    ("learner update", "fiasco_sim.experiment.episode", "Episode.update", None),
    ("  SVM fit", "fiasco_sim.learning.linear_svm", "LinearSVM.fit", "learner update"),
    (
        "  pseudo-exemplar draws",
        "fiasco_sim.learning.fiasco",
        "draw_pseudo_exemplars",
        "learner update",
    ),
    ("learner evaluation (test set)", "fiasco_sim.experiment.episode", "Episode.evaluate", None),
    ("ACS ranking", "fiasco_sim.experiment.episode", "Episode.rank", None),
    ("navigator step", "fiasco_sim.navigation.navigator", "Navigator.step", None),
    (
        "  prior map's virtual scan",
        "fiasco_sim.navigation.prior_map",
        "PriorMap.virtual_scan",
        "navigator step",
    ),
    (
        "  geodesic item force",
        "fiasco_sim.navigation.context",
        "ModeContext._geodesic_item_force",
        "navigator step",
    ),
    ("  A* plans", "fiasco_sim.navigation.astar", "plan_astar", "navigator step"),
    ("physics (mj_step, 5 per control step)", "fiasco_sim.sim.robot_sim", "RobotSim.step", None),
    ("range scan (mj_multiRay)", "fiasco_sim.sim.robot_sim", "RobotSim.range_scan", None),
    ("line of sight", "fiasco_sim.experiment.environment", "SimEnvironment.in_sight", None),
    (
        "camera examples at collection",
        "fiasco_sim.experiment.camera",
        "CameraInstances.examples",
        None,
    ),
    ("perceived field: looks", "fiasco_sim.experiment.perceived", "PerceivedField.look", None),
    (
        "  head renders (depth, rgb, seg)",
        "fiasco_sim.experiment.environment",
        "SimEnvironment.head_view",
        "perceived field: looks",
    ),
    (
        "  grid detector",
        "fiasco_sim.perception.grid_detector",
        "GridDetector.detect",
        "perceived field: looks",
    ),
    (
        "  crops through the backbone",
        "fiasco_sim.experiment.camera",
        "CameraInstances.crop_features",
        "perceived field: looks",
    ),
    (
        "perceived field: interval end (re-predict views)",
        "fiasco_sim.experiment.perceived",
        "PerceivedField.end_interval",
        None,
    ),
)


class PartClock:
    """Wall time and calls of each of :data:`PARTS`, by wrapping the functions in place."""

    def __init__(self) -> None:
        self.seconds: dict[str, float] = collections.defaultdict(float)
        self.calls: collections.Counter[str] = collections.Counter()
        for label, module, qualname, _ in PARTS:
            owner = importlib.import_module(module)
            *path, name = qualname.split(".")
            for attr in path:
                owner = getattr(owner, attr)
            setattr(owner, name, self._timed(label, getattr(owner, name)))
            if not path:  # a module function: also where it was imported by name
                for mod in list(sys.modules.values()):
                    if (
                        mod is not None
                        and getattr(mod, "__name__", "").startswith("fiasco_sim.")
                        and getattr(mod, name, None) is getattr(owner, name).__wrapped__
                    ):
                        setattr(mod, name, getattr(owner, name))

    def _timed(self, label: str, fn):  # type: ignore[no-untyped-def]
        @functools.wraps(fn)
        def timed(*args, **kwargs):  # type: ignore[no-untyped-def]
            start = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                self.seconds[label] += time.perf_counter() - start
                self.calls[label] += 1

        return timed

    def reset(self) -> None:
        self.seconds.clear()
        self.calls.clear()

    def table(self, episode_s: float) -> list[str]:
        rows = [
            "| part | wall s | calls | ms per call | share of the episode |",
            "|---|---|---|---|---|",
        ]
        top = 0.0
        for label, _, _, parent in PARTS:
            t, n = self.seconds.get(label, 0.0), self.calls.get(label, 0)
            if parent is None:
                top += t
            if n:
                rows.append(
                    f"| {label} | {t:.1f} | {n} | {1e3 * t / n:.3f} | {100 * t / episode_s:.1f} % |"
                )
        rest = episode_s - top
        rows.append(
            f"| the rest (control loop, sensing, logging) | {rest:.1f} | | | "
            f"{100 * rest / episode_s:.1f} % |"
        )
        return rows


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument(
        "--task",
        default="store_grocery",
        help="task of the dataset-mode run (default store_grocery)",
    )
    p.add_argument("--camera-task", default="store_procedural", help="task of the camera-mode run")
    p.add_argument("--modes", default="dataset,camera", help="dataset, camera or both")
    p.add_argument("--intervals", type=int, default=30, help="intervals per run (default 30)")
    p.add_argument(
        "--camera-intervals", type=int, default=5, help="intervals of the camera run (default 5)"
    )
    p.add_argument("--repeats", type=int, default=3, help="runs per mode; the median is reported")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE")
    p.add_argument(
        "--breakdown", action="store_true", help="time the episode's parts (median run's table)"
    )
    args = p.parse_args(argv)
    clock = PartClock() if args.breakdown else None
    tables: list[tuple[str, list[str]]] = []

    from fiasco_sim.experiment.runner import flag_overrides, resolve, run_episode

    rows = []
    for mode in [m.strip() for m in args.modes.split(",") if m.strip()]:
        task = args.task if mode == "dataset" else args.camera_task
        n = args.intervals if mode == "dataset" else args.camera_intervals
        overrides = [*args.overrides, f"protocol.n_intervals={n}", *flag_overrides(source=mode)]
        try:
            run = resolve(task, overrides)
        except FiascoError as exc:
            print(f"{mode}: {exc}", file=sys.stderr)
            return 2
        episode, setup, sim_time, parts = [], [], 0.0, []
        for k in range(args.repeats):
            if clock is not None:
                clock.reset()
            record = run_episode(run)
            episode.append(record["timings"]["episode_s"])
            if clock is not None:
                parts.append(clock.table(episode[-1]))
            setup.append(record["timings"]["setup_s"])
            sim_time = record["sim_time_s"]
            print(
                f"  {mode} run {k + 1}/{args.repeats}: {sim_time:.0f} s simulated, episode "
                f"{episode[-1]:.1f} s wall, setup {setup[-1]:.1f} s, avg. incr. acc. "
                f"{record['average_incremental_accuracy']:.3f}",
                flush=True,
            )
        med = statistics.median(episode)
        if parts:
            k = min(
                range(len(episode)), key=lambda i: abs(episode[i] - med)
            )  # the run nearest the median
            tables.append((f"{mode}, {task}, run {k + 1}", parts[k]))
        rows.append((mode, task, n, sim_time, med, statistics.median(setup), sim_time / med))
    print()
    print(
        "| mode | task | intervals | simulated s | episode wall s (median) | "
        "setup s | x real time |"
    )
    print("|---|---|---|---|---|---|---|")
    for mode, task, n, sim_time, med, setup, speed in rows:
        print(f"| {mode} | {task} | {n} | {sim_time:.0f} | {med:.1f} | {setup:.1f} | {speed:.1f} |")
    for title, table in tables:
        print(f"\nwhere the time goes ({title}):")
        print("\n".join(table))
    return 0


if __name__ == "__main__":
    sys.exit(main())
