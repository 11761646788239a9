"""``fiasco-sim sweep [TASK]``: a grid of runs in parallel, resumable, with summary and plot."""

from __future__ import annotations

import argparse
import typing
from pathlib import Path

from fiasco_sim.commands.run import add_run_options
from fiasco_sim.errors import FiascoError


def add_parser(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = subparsers.add_parser(
        "sweep",
        help="run a grid of episodes (learner x ACS x navigation x seed) in parallel",
        description="Run every combination in parallel processes, one record per run under "
        "OUT/runs/, resuming finished runs; then OUT/summary.csv and OUT/accuracy.png.",
    )
    add_run_options(p)
    p.add_argument(
        "--learner",
        default=None,
        metavar="L[,L]",
        help="fiasco, svm, slda, cec, fact, comma-separated (default: the task's)",
    )
    p.add_argument(
        "--acs", default=None, metavar="all|S[,S]", help="ACS strategies (default: the task's)"
    )
    p.add_argument(
        "--nav", default=None, metavar="all|M[,M]", help="navigation modes (default: the task's)"
    )
    p.add_argument("--source", default=None, metavar="dataset|camera", help="instance source(s)")
    p.add_argument("--seeds", type=int, default=10, help="number of seeds (default 10)")
    p.add_argument("--first-seed", type=int, default=0, help="first seed (default 0)")
    p.add_argument(
        "--workers", type=int, default=None, help="parallel processes (default: CPU count)"
    )
    p.add_argument(
        "--out", default=None, metavar="DIR", help="output directory (default: runs/sweeps/<task>)"
    )
    p.add_argument("--backend", choices=("process", "ray"), default="process")
    p.add_argument("--address", default=None, help="Ray cluster address (with --backend ray)")
    p.add_argument(
        "--ray-retries",
        type=int,
        default=None,
        metavar="N",
        help="with --backend ray: reruns of a run whose worker or node died (default 3)",
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_run)


def _strategies() -> tuple[list[str], list[str]]:
    """(the strategies of ``--acs all``, every registered one: the test-set ceiling may be
    named)."""
    from fiasco_sim.learning.strategy_registry import strategy_names

    return list(strategy_names()), list(strategy_names(every=True))


def _modes() -> list[str]:
    from fiasco_sim.navigation.config import NavigationMode

    return list(typing.get_args(NavigationMode))


def _run(args: argparse.Namespace) -> int:
    import os

    from fiasco_sim.experiment.runner import check_spec, current_config, flag_overrides, resolve
    from fiasco_sim.experiment.sweep import DEFAULT_RAY_RETRIES, parse_list, plan_runs, run_sweep
    from fiasco_sim.storage import check_output_dir

    if args.seeds < 1:
        raise FiascoError(f"--seeds must be >= 1, got {args.seeds}")
    if args.first_seed < 0:
        raise FiascoError(f"--first-seed must be >= 0, got {args.first_seed}")
    if args.workers is not None and args.workers < 1:
        raise FiascoError(f"--workers must be >= 1, got {args.workers}")
    if args.address is not None and args.backend != "ray":
        raise FiascoError("--address is only used with --backend ray")
    if args.ray_retries is not None and args.backend != "ray":
        raise FiascoError("--ray-retries is only used with --backend ray")
    if args.ray_retries is not None and args.ray_retries < 0:
        raise FiascoError(f"--ray-retries must be >= 0, got {args.ray_retries}")
    if args.out is not None:
        check_output_dir(args.out, "--out")
    # one strategy named: its settings (learner.acs_options) are checked against it, not the task's
    single = args.acs is not None and args.acs.strip() != "all" and "," not in args.acs
    base = resolve(
        args.task, [*args.overrides, *(flag_overrides(acs=args.acs.strip()) if single else [])]
    )
    labels = base.labels()
    from fiasco_sim.experiment.config import LEARNERS

    learners = (
        parse_list(args.learner, list(LEARNERS), "learner") if args.learner else [labels["learner"]]
    )
    in_all, every = _strategies()
    acs = (
        (in_all if args.acs.strip() == "all" else parse_list(args.acs, every, "ACS strategy"))
        if args.acs
        else [labels["acs"]]
    )
    navs = parse_list(args.nav, _modes(), "navigation mode") if args.nav else [labels["nav"]]
    sources = (
        parse_list(args.source, ["dataset", "camera"], "source")
        if args.source
        else [labels["source"]]
    )
    task = args.task if args.task is not None else base.task_name
    seeds = list(range(args.first_seed, args.first_seed + args.seeds))
    runs = plan_runs(
        task,
        learners=learners,
        acs=acs,
        navs=navs,
        seeds=seeds,
        sources=sources,
        overrides=args.overrides,
    )
    out = check_output_dir(
        args.out if args.out is not None else Path("runs") / "sweeps" / base.task_name, "--out"
    )
    workers = args.workers if args.workers is not None else max(1, os.cpu_count() or 1)
    result = run_sweep(
        runs,
        out,
        workers=workers,
        backend=args.backend,
        address=args.address,
        progress=not args.quiet,
        check=check_spec,
        current_config=current_config,
        ray_retries=DEFAULT_RAY_RETRIES if args.ray_retries is None else args.ray_retries,
    )
    print(
        f"{len(result.completed)} runs done, {len(result.skipped)} already finished, "
        f"{len(result.failed)} failed; output in {out}"
    )
    if result.stale:
        print(
            f"  {len(result.stale)} of the runs had records made under another config (a default "
            "changed since): rerun, not reused"
        )
    for run_id, message in sorted(result.failed.items()):
        print(f"  failed {run_id}: {message}")
    if result.failed:
        print(
            "the finished records are kept: run the same command again to rerun only the failed "
            "runs"
        )
    if result.summary_csv is not None:
        print(f"summary: {result.summary_csv}\nplot: {result.accuracy_png}")
    return 1 if result.failed else 0
