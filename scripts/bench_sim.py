"""Simulation benchmark: scene build time, physics steps/s, head-camera render fps.

Prints one table of medians over several runs. The machine is shared and noisy (other jobs
compete for its two cores): treat the figures as lower bounds, and compare rows measured in
the same invocation.

    .venv/bin/python scripts/bench_sim.py                        # store_procedural
    .venv/bin/python scripts/bench_sim.py --task store_grocery   # needs FIASCO_GROCERY_ROOT
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time

import fiasco_sim.gl  # noqa: F401  (chooses MUJOCO_GL before mujoco is imported)

SIZES = ((320, 240), (640, 480))
KINDS = ("rgb", "depth", "segmentation")


def median_time(fn, runs: int) -> float:
    times = []
    for _ in range(runs):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def frame_rate(render, frames: int, runs: int) -> str:
    """``"wall fps (CPU ms per frame)"``, medians over runs.

    CPU time counts every thread of this process (llvmpipe's too), so it moves much less
    than wall time when other jobs compete for the cores.
    """
    walls, cpus = [], []
    for _ in range(runs):
        t0, c0 = time.perf_counter(), time.process_time()
        for _ in range(frames):
            render()
        walls.append(time.perf_counter() - t0)
        cpus.append(time.process_time() - c0)
    return (
        f"{frames / statistics.median(walls):4.0f} fps "
        f"({1000 * statistics.median(cpus) / frames:5.1f} ms CPU)"
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--task", default="store_procedural", help="task name or path (default: store_procedural)"
    )
    parser.add_argument(
        "--runs", type=int, default=5, help="runs per figure; the median is printed (default: 5)"
    )
    parser.add_argument(
        "--frames", type=int, default=40, help="frames per render run (default: 40)"
    )
    parser.add_argument(
        "--steps", type=int, default=2000, help="physics steps per run (default: 2000)"
    )
    parser.add_argument(
        "--container",
        type=int,
        default=7,
        help="camera stands at this container's approach pose (default: 7)",
    )
    args = parser.parse_args(argv)

    from fiasco_sim.commands.scene import look_down_tilt
    from fiasco_sim.gl import gl_info
    from fiasco_sim.sim import RobotSim
    from fiasco_sim.task import load_task
    from fiasco_sim.world import build_scene

    task = load_task(args.task)
    rows: list[tuple[str, str]] = []
    build_runs = max(1, min(args.runs, 3))
    build_s = median_time(lambda: build_scene(task.world), build_runs)
    scene = build_scene(task.world)
    compile_s = median_time(scene.compile, build_runs)
    sim_s = median_time(lambda: RobotSim(scene, task.sim).close(), build_runs)
    rows.append(("scene build (build_scene)", f"{build_s:.2f} s"))
    rows.append(("scene compile (MjModel)", f"{compile_s:.2f} s"))
    rows.append(("RobotSim from a built scene", f"{sim_s:.2f} s"))

    with RobotSim(scene, task.sim) as sim:
        rows.insert(
            0,
            (
                "scene",
                f"{args.task}: {len(scene.containers)} containers, {len(scene.items)} items, "
                f"{sim.model.ngeom} geoms, {sim.model.ntex} textures",
            ),
        )
        sim.set_base_velocity(0.5, 0.0, 0.3)

        def physics() -> None:
            sim.step(args.steps)

        physics_s = median_time(physics, args.runs)
        rows.append(
            (
                "physics steps/s (robot driving)",
                f"{args.steps / physics_s:,.0f} "
                f"({args.steps / physics_s * sim.model.opt.timestep:.0f}x real time)",
            )
        )
        container = scene.containers[min(args.container, len(scene.containers) - 1)]

        def at_start() -> None:
            sim.set_pose(*scene.start_pose)
            sim.set_head(0.0, 0.2, instant=True)

        def at_container() -> None:
            sim.set_pose(*container.approach)
            sim.set_head(0.0, look_down_tilt(sim, container.position), instant=True)

        # Both views render the same frames per run; the table shows the two side by side.
        views = (("start", at_start), (f"container {container.id}", at_container))
        for width, height in SIZES:
            for kind in KINDS:
                figures = []
                for _name, place in views:
                    place()
                    sim.render_head(width, height, kind=kind)  # make the renderer first
                    figures.append(
                        frame_rate(
                            lambda w=width, h=height, k=kind: sim.render_head(w, h, kind=k),
                            args.frames,
                            args.runs,
                        )
                    )
                rows.append((f"head {kind} {width}x{height}", " | ".join(figures)))
        sim.frustum_culling = False
        figures = []
        for _name, place in views:
            place()
            figures.append(frame_rate(lambda: sim.render_head(320, 240), args.frames, args.runs))
        rows.append(("head rgb 320x240, no culling", " | ".join(figures)))
        sim.frustum_culling = True
        few = max(1, args.frames // 4)
        sim.render_top(640, 640)
        rows.append(
            ("top view rgb 640x640", frame_rate(lambda: sim.render_top(640, 640), few, args.runs))
        )
        at_container()
        sim.render_head(640, 480, quality="video")
        rows.append(
            (
                "head rgb 640x480, video quality (container)",
                frame_rate(lambda: sim.render_head(640, 480, quality="video"), few, args.runs),
            )
        )

    gl = gl_info()
    rows.append(("GL", f"{gl['backend']}, {gl['renderer']}"))
    import os

    rows.append(
        ("threads", f"LP_NUM_THREADS={os.environ.get('LP_NUM_THREADS')}, cpus={os.cpu_count()}")
    )
    width = max(len(k) for k, _ in rows)
    print(
        f"{'measure':<{width}}  median of {args.runs} runs; "
        f"head views: start | container {container.id}"
    )
    print("-" * (width + 30))
    for key, value in rows:
        print(f"{key:<{width}}  {value}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
