"""``fiasco-sim run [TASK]``: one episode (task × learner × ACS × navigation × seed) →
record.json."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING

from fiasco_sim.errors import FiascoError

if TYPE_CHECKING:
    from tqdm import tqdm as Bar

    from fiasco_sim.experiment.record import EpisodeLog


def add_run_options(p: argparse.ArgumentParser) -> None:
    """Options shared by ``run`` and ``sweep``: the task and ``--set`` overrides."""
    p.add_argument(
        "task",
        nargs="?",
        default=None,
        metavar="TASK",
        help="task name in tasks/ or a path to a task file (default: store_procedural)",
    )
    p.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a task setting, e.g. --set protocol.n_intervals=5 (repeatable)",
    )


def add_parser(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = subparsers.add_parser(
        "run",
        help="run one episode and write its record",
        description="Run one episode of TASK and write OUT/record.json (accuracy curve, costs, "
        "config, versions). With no arguments: the embedded default store_procedural.",
    )
    add_run_options(p)
    from fiasco_sim.experiment.config import LEARNERS

    p.add_argument(
        "--learner", choices=LEARNERS, default=None, help="learner (default: the task's)"
    )
    p.add_argument(
        "--acs", default=None, metavar="STRATEGY", help="ACS strategy (default: the task's)"
    )
    p.add_argument(
        "--nav",
        default=None,
        metavar="MODE",
        help="navigation mode: potential_field, astar, ompl, hybrid (default: the task's)",
    )
    p.add_argument("--source", default=None, metavar="dataset|camera", help="instance source")
    p.add_argument("--seed", type=int, default=None, help="run seed (default: the task's)")
    p.add_argument(
        "--out", default=None, metavar="DIR", help="output directory (default: runs/<run id>)"
    )
    p.add_argument(
        "--video", default=None, metavar="FILE.mp4", help="also render the episode as a video"
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from fiasco_sim.config import as_overrides
    from fiasco_sim.experiment.assembly import protocol_entry
    from fiasco_sim.experiment.record import write_record
    from fiasco_sim.experiment.runner import flag_overrides, resolve, run_episode
    from fiasco_sim.storage import check_output_dir, check_output_file

    if args.seed is not None and args.seed < 0:
        raise FiascoError(f"--seed must be >= 0, got {args.seed}")
    if args.video is not None and Path(args.video).suffix.lower() != ".mp4":
        raise FiascoError(f"--video must name an .mp4 file, got {args.video!r}")
    if args.out is not None:
        check_output_dir(args.out, "--out")
    if args.video is not None:
        check_output_file(args.video, "--video")
    # the edge: --set strings are parsed once here; the flags are overrides of their keys
    overrides = [
        *as_overrides(args.overrides),
        *flag_overrides(
            learner=args.learner, acs=args.acs, nav=args.nav, source=args.source, seed=args.seed
        ),
    ]
    run = resolve(args.task, overrides)
    labels = run.labels()
    run_id = (
        f"{run.task_name}-{labels['source']}-{labels['learner']}-{labels['acs']}-{labels['nav']}"
        f"-s{run.seed}"
    )
    out = check_output_dir(args.out if args.out is not None else Path("runs") / run_id, "--out")
    entry = protocol_entry(run.protocol.protocol)
    bars: list[Bar] = []  # the episode's bar, started once the setup (with its own bars) is done

    def start() -> None:
        bars.append(
            tqdm(total=entry.length(run.protocol), desc=run_id, unit=entry.unit, disable=args.quiet)
        )

    def progress(done: int, _total: int, log: EpisodeLog) -> None:
        bar = bars[0]
        bar.update(done - bar.n)
        if log.curve_accuracy:
            bar.set_postfix(acc=f"{log.curve_accuracy[-1]:.3f}")

    try:
        record = run_episode(
            run, video=args.video, progress=not args.quiet, on_progress=progress, on_start=start
        )
    finally:
        for bar in bars:
            bar.close()
    path = write_record(out, record)
    print(
        f"{run_id}: average incremental accuracy {record['average_incremental_accuracy']:.3f}, "
        f"final {record['final_accuracy']:.3f} ({record['sim_time_s']:.0f} s simulated in "
        f"{record['timings']['wall_time_s']:.1f} s wall)"
    )
    print(f"record: {path}")
    if args.video is not None:
        print(f"video: {args.video}")
    return 0
