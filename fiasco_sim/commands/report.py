"""``fiasco-sim report DIR``: markdown table and plots from a directory of run records."""

from __future__ import annotations

import argparse


def add_parser(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = subparsers.add_parser(
        "report",
        help="markdown table and plots from a sweep (or any directory of run records)",
        description="Summarise every record.json under DIR: DIR/report.md, summary.csv, "
        "accuracy.png and cost.png (train time per update, FIASco vs batch SVM).",
    )
    p.add_argument("directory", metavar="DIR", help="a sweep or run output directory")
    p.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    from fiasco_sim.experiment.report import make_report
    from fiasco_sim.storage import check_output_dir

    check_output_dir(args.directory, "DIR")  # the report is written into DIR
    report = make_report(args.directory)
    print(report.markdown)
    print(f"{report.n_records} records; wrote " + ", ".join(str(p) for p in report.paths))
    return 0
