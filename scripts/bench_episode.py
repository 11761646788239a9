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
"""

from __future__ import annotations

import argparse
import statistics
import sys

from fiasco_sim.errors import FiascoError


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--task", default="store_grocery", help="task of the dataset-mode run (default store_grocery)")
    p.add_argument("--camera-task", default="store_procedural", help="task of the camera-mode run")
    p.add_argument("--modes", default="dataset,camera", help="dataset, camera or both")
    p.add_argument("--intervals", type=int, default=30, help="intervals per run (default 30)")
    p.add_argument("--camera-intervals", type=int, default=5, help="intervals of the camera run (default 5)")
    p.add_argument("--repeats", type=int, default=3, help="runs per mode; the median is reported")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE")
    args = p.parse_args(argv)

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
        episode, setup, sim_time = [], [], 0.0
        for k in range(args.repeats):
            record = run_episode(run)
            episode.append(record["timings"]["episode_s"])
            setup.append(record["timings"]["setup_s"])
            sim_time = record["sim_time_s"]
            print(f"  {mode} run {k + 1}/{args.repeats}: {sim_time:.0f} s simulated, episode "
                  f"{episode[-1]:.1f} s wall, setup {setup[-1]:.1f} s, avg. incr. acc. "
                  f"{record['average_incremental_accuracy']:.3f}", flush=True)
        med = statistics.median(episode)
        rows.append((mode, task, n, sim_time, med, statistics.median(setup), sim_time / med))
    print()
    print("| mode | task | intervals | simulated s | episode wall s (median) | setup s | x real time |")
    print("|---|---|---|---|---|---|---|")
    for mode, task, n, sim_time, med, setup, speed in rows:
        print(f"| {mode} | {task} | {n} | {sim_time:.0f} | {med:.1f} | {setup:.1f} | {speed:.1f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
