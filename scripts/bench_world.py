"""World benchmark: scene build time of each task (build_scene, MJCF text, MuJoCo compile).

Prints a table of medians over several runs, each in a fresh scene (the Grocery Store list
files are parsed once per process and then cached; ``first`` is the first run's total, which
includes that, and the texture encoding that later builds of the same classes reuse;
``1st cpu`` is its CPU time). ``total`` is wall-clock, ``cpu`` the process CPU time of the same
work: on a shared, oversubscribed machine the wall time is inflated and the CPU time is the better
estimate of what a quiet machine gives. The grocery tasks need FIASCO_GROCERY_ROOT.

    .venv/bin/python scripts/bench_world.py                  # all four tasks
    .venv/bin/python scripts/bench_world.py --runs 7 lab_procedural
"""

from __future__ import annotations

import argparse
import statistics
import time

import fiasco_sim.gl  # noqa: F401  (chooses MUJOCO_GL before mujoco is imported)

TASKS = ("store_procedural", "store_grocery", "lab_procedural", "lab_grocery")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "tasks", nargs="*", default=list(TASKS), help="task names or paths (default: all four)"
    )
    parser.add_argument(
        "--runs", type=int, default=5, help="runs per task; medians are printed (default: 5)"
    )
    args = parser.parse_args(argv)

    from fiasco_sim.errors import FiascoError
    from fiasco_sim.task import load_task
    from fiasco_sim.world import build_scene

    header = (
        f"{'task':<18} {'build_scene':>11} {'to_xml':>8} {'compile':>8} {'total':>8} {'cpu':>8} "
        f"{'first':>8} {'1st cpu':>8} "
        f"{'geoms':>6} {'items':>6} {'textures':>8}"
    )
    print(header)
    print("-" * len(header))
    for name in args.tasks:
        try:
            task = load_task(name)
        except FiascoError as exc:
            print(f"{name:<18} skipped: {exc}")
            continue
        rows = []
        for _ in range(args.runs):
            c0 = time.process_time()
            t0 = time.perf_counter()
            scene = build_scene(task.world)
            t1 = time.perf_counter()
            scene.to_xml()
            t2 = time.perf_counter()
            model = scene.compile()
            t3 = time.perf_counter()
            rows.append((t1 - t0, t2 - t1, t3 - t2, t3 - t0, time.process_time() - c0))
        med = [statistics.median(r[i] for r in rows) for i in range(5)]
        print(
            f"{name:<18} {med[0]:>10.2f}s {med[1]:>7.2f}s {med[2]:>7.2f}s {med[3]:>7.2f}s "
            f"{med[4]:>7.2f}s {rows[0][3]:>7.2f}s {rows[0][4]:>7.2f}s "
            f"{model.ngeom:>6} {len(scene.items):>6} {model.ntex:>8}"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
