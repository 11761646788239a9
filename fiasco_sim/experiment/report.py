"""``fiasco-sim report DIR``: a markdown table and the figures from any directory of run records.

Finds every valid ``record.json`` under ``DIR`` (a sweep, a single run, or several sweeps),
groups them per configuration and writes ``DIR/report.md`` (the table of average
incremental and final accuracy with 95 % t-intervals, plus machine-dependent costs),
``DIR/accuracy.png`` per protocol, and ``DIR/cost.png`` — train time per update against
simulated time (or requests) for FIASco vs the batch SVM, the paper's computational-cost figure.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from fiasco_sim.errors import MissingResourceError
from fiasco_sim.experiment.aggregate import (
    cost_rows,
    markdown_table,
    summary_rows,
    write_summary_csv,
)
from fiasco_sim.experiment.sweep import collect_records
from fiasco_sim.storage import atomic_open


@dataclass
class Report:
    """What ``make_report`` wrote."""

    markdown: str
    paths: list[Path] = field(default_factory=list)
    n_records: int = 0


def make_report(directory: str | Path) -> Report:
    """Write ``report.md``, ``summary.csv`` and the figures for the records under ``directory``."""
    from fiasco_sim.experiment.plots import accuracy_figure, collected_figure, cost_figure

    directory = Path(directory)
    if not directory.is_dir():
        raise MissingResourceError(f"report: {directory} is not a directory")
    records = collect_records(directory)
    if not records:
        raise MissingResourceError(f"report: no valid run records (record.json) under {directory}")
    rows = summary_rows(records)
    costs = cost_rows(records)
    paths = [write_summary_csv(directory / "summary.csv", rows)]
    units = sorted({r["curve"]["x_unit"] for r in records})
    figures = []
    for unit in units:
        subset = [r for r in records if r["curve"]["x_unit"] == unit]
        name = (
            "accuracy.png"
            if len(units) == 1
            else f"accuracy_{'interval' if unit == 's' else 'request'}.png"
        )
        paths.append(accuracy_figure(subset, directory / name, title=subset[0]["task"]))
        figures.append(name)
        if any("classes_collected" in r["curve"] for r in subset):
            name = (
                "collected.png"
                if len(units) == 1
                else f"collected_{'interval' if unit == 's' else 'request'}.png"
            )
            paths.append(collected_figure(subset, directory / name, title=subset[0]["task"]))
            figures.append(name)
        cost_name = (
            "cost.png"
            if len(units) == 1
            else f"cost_{'interval' if unit == 's' else 'request'}.png"
        )
        paths.append(cost_figure(subset, directory / cost_name))
        figures.append(cost_name)
    lines = [
        f"# Report: {directory}",
        "",
        f"{len(records)} runs in {len(rows)} configurations. Accuracy is on the fixed test set of "
        "all scene classes (unseen classes count as wrong); ± is the half-width of the 95 % "
        "t-interval over seeds. Train time per update is wall-clock on the machine that ran it.",
        "",
        markdown_table(rows, costs),
    ]
    lines += [f"![{name}]({name})" for name in figures]
    markdown = "\n".join(lines) + "\n"
    with atomic_open(directory / "report.md", "w", encoding="utf-8") as fh:
        fh.write(markdown)
    paths.insert(0, directory / "report.md")
    return Report(markdown, paths, len(records))
