"""Aggregate run records per configuration: mean, std and 95 % t-intervals across seeds.

A *configuration* is everything a run is labelled with except its seed (task, protocol,
instance source, learner, ACS strategy, navigation mode). The summary columns are
deterministic functions of the records' accuracy curves — wall-clock timings are reported
separately (:func:`cost_rows`) — so an interrupted-and-resumed sweep summarises identically to
an uninterrupted one.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, TypedDict

import numpy as np

from fiasco_sim.storage import write_csv

if TYPE_CHECKING:
    from fiasco_sim.experiment.record import Record

CONFIG_KEYS = ("task", "protocol", "source", "learner", "acs", "nav")
SUMMARY_FIELDS = (
    *CONFIG_KEYS,
    "n_runs",
    "aia_mean",
    "aia_std",
    "aia_ci95",
    "final_mean",
    "final_std",
    "final_ci95",
    "distance_mean_m",
    "collisions_mean",
    "escapes_mean",
    "time_escaping_mean_s",
    "time_exploring_mean_s",
    "classes_collected_mean",
    "classes_collected_min",
)


class SummaryRow(TypedDict):
    """One configuration's row of :func:`summary_rows` (the columns of :data:`SUMMARY_FIELDS`)."""

    task: str
    protocol: str
    source: str
    learner: str
    acs: str
    nav: str
    n_runs: int
    aia_mean: float
    aia_std: float
    aia_ci95: float
    final_mean: float
    final_std: float
    final_ci95: float
    distance_mean_m: float
    collisions_mean: float
    escapes_mean: float
    time_escaping_mean_s: float
    time_exploring_mean_s: float
    classes_collected_mean: float
    classes_collected_min: float


class CostRow(TypedDict):
    """One configuration's row of :func:`cost_rows` (machine-dependent timings)."""

    task: str
    protocol: str
    source: str
    learner: str
    acs: str
    nav: str
    train_time_per_update_s: float
    wall_time_s: float
    sim_time_s: float


def config_key(record: Record) -> tuple[str, ...]:
    """The configuration a record belongs to (its labels without the seed)."""
    labels = record["labels"]
    return (record["task"], *(str(labels.get(k)) for k in CONFIG_KEYS[1:]))


def config_label(key: Sequence[str], varying: Sequence[int] | None = None) -> str:
    """A short legend label: the parts of ``key`` that vary across the plotted configurations."""
    idx = range(len(key)) if varying is None else varying
    parts = [str(key[i]) for i in idx]
    return " / ".join(parts) if parts else str(key[-1])


def varying_positions(keys: Sequence[Sequence[str]]) -> list[int]:
    """Indices of configuration fields that differ between ``keys`` (for legends)."""
    if len(keys) <= 1:
        return [CONFIG_KEYS.index("learner"), CONFIG_KEYS.index("acs")]
    return [i for i in range(len(CONFIG_KEYS)) if len({k[i] for k in keys}) > 1]


def group_records(
    records: Iterable[Record],
) -> dict[tuple[str, ...], list[Record]]:
    """Records grouped by configuration, each group sorted by seed; groups in sorted order."""
    groups: dict[tuple[str, ...], list[Record]] = {}
    for r in records:
        groups.setdefault(config_key(r), []).append(r)
    return {k: sorted(groups[k], key=lambda r: r["seed"]) for k in sorted(groups)}


def mean_std_ci(values: Sequence[float], confidence: float = 0.95) -> tuple[float, float, float]:
    """Mean, sample std (ddof=1) and the half-width of the t-distribution confidence interval.

    With one value the std and interval are NaN (undefined), not zero.
    """
    from scipy import stats

    v = np.asarray(values, dtype=float)
    n = v.size
    if n == 0:
        return math.nan, math.nan, math.nan
    mean = float(v.mean())
    if n == 1:
        return mean, math.nan, math.nan
    std = float(v.std(ddof=1))
    half = float(stats.t.ppf(0.5 + confidence / 2, n - 1) * std / math.sqrt(n))
    return mean, std, half


def summary_rows(records: Iterable[Record]) -> list[SummaryRow]:
    """One row per configuration with the statistics of :data:`SUMMARY_FIELDS`."""
    rows = []
    for key, group in group_records(records).items():
        aia = mean_std_ci([r["average_incremental_accuracy"] for r in group])
        final = mean_std_ci([r["final_accuracy"] for r in group])
        task, protocol, source, learner, acs, nav = key
        collected_mean, collected_min = _collected(group)
        row: SummaryRow = {
            "task": task,
            "protocol": protocol,
            "source": source,
            "learner": learner,
            "acs": acs,
            "nav": nav,
            "n_runs": len(group),
            "aia_mean": aia[0],
            "aia_std": aia[1],
            "aia_ci95": aia[2],
            "final_mean": final[0],
            "final_std": final[1],
            "final_ci95": final[2],
            "distance_mean_m": float(np.mean([r["distance_driven_m"] for r in group])),
            "collisions_mean": float(np.mean([r["collisions"] for r in group])),
            "escapes_mean": float(np.mean([r["escapes"] for r in group])),
            "time_escaping_mean_s": float(np.mean([r["time_escaping_s"] for r in group])),
            "time_exploring_mean_s": float(np.mean([r["time_exploring_s"] for r in group])),
            "classes_collected_mean": collected_mean,
            "classes_collected_min": collected_min,
        }
        rows.append(row)
    return rows


def _collected(group: Sequence[Record]) -> tuple[float, float]:
    """Mean and minimum of the distinct classes collected by the end (NaN without the curve)."""
    final = [
        r["curve"]["classes_collected"][-1] for r in group if r["curve"].get("classes_collected")
    ]
    if len(final) < len(group):
        return math.nan, math.nan
    return float(np.mean(final)), float(min(final))


def cost_rows(records: Iterable[Record]) -> list[CostRow]:
    """Per configuration: mean train time per update and mean wall time (machine dependent)."""
    rows: list[CostRow] = []
    for key, group in group_records(records).items():
        task, protocol, source, learner, acs, nav = key
        rows.append(
            {
                "task": task,
                "protocol": protocol,
                "source": source,
                "learner": learner,
                "acs": acs,
                "nav": nav,
                "train_time_per_update_s": float(
                    np.mean([r["timings"]["train_time_per_update_s"] for r in group])
                ),
                "wall_time_s": float(np.mean([r["timings"]["wall_time_s"] for r in group])),
                "sim_time_s": float(np.mean([r["sim_time_s"] for r in group])),
            }
        )
    return rows


def write_summary_csv(
    path: str | Path, rows: Sequence[Mapping[str, object]], fields: Sequence[str] = SUMMARY_FIELDS
) -> Path:
    """Write rows as CSV atomically (floats with 6 decimals, so reruns compare byte for byte)."""
    return write_csv(path, rows, fields)


def _config_of(row: SummaryRow | CostRow) -> tuple[str, ...]:
    """A row's configuration (its :data:`CONFIG_KEYS` values, in order)."""
    return (row["task"], row["protocol"], row["source"], row["learner"], row["acs"], row["nav"])


def pct(mean: float, half: float) -> str:
    """``71.3 ± 2.1`` in percent (``71.3`` when the interval is undefined)."""
    if math.isnan(mean):
        return "–"
    if math.isnan(half):
        return f"{100 * mean:.1f}"
    return f"{100 * mean:.1f} ± {100 * half:.1f}"


def _collected_text(row: SummaryRow) -> str:
    mean, low = row["classes_collected_mean"], row["classes_collected_min"]
    return "–" if math.isnan(mean) else f"{mean:.1f} ({low:.0f})"


def markdown_table(rows: Sequence[SummaryRow], costs: Sequence[CostRow] | None = None) -> str:
    """The summary as a markdown table: AIA and final accuracy (% ± 95 % CI) per configuration."""
    cost_by_key = {_config_of(c): c for c in (costs or [])}
    header = [
        "task",
        "protocol",
        "source",
        "learner",
        "ACS",
        "nav",
        "runs",
        "avg. incr. acc. % (95% CI)",
        "final acc. % (95% CI)",
        "distance m",
        "collisions",
        "escapes",
        "escaping s",
        "exploring s",
        "classes collected (min)",
        "train s/update",
    ]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for r in rows:
        cost = cost_by_key.get(_config_of(r))
        train = f"{cost['train_time_per_update_s']:.3f}" if cost else "–"
        lines.append(
            "| "
            + " | ".join(
                [
                    str(r["task"]),
                    str(r["protocol"]),
                    str(r["source"]),
                    str(r["learner"]),
                    str(r["acs"]),
                    str(r["nav"]),
                    str(r["n_runs"]),
                    pct(r["aia_mean"], r["aia_ci95"]),
                    pct(r["final_mean"], r["final_ci95"]),
                    f"{r['distance_mean_m']:.0f}",
                    f"{r['collisions_mean']:.1f}",
                    f"{r['escapes_mean']:.1f}",
                    f"{r['time_escaping_mean_s']:.0f}",
                    f"{r['time_exploring_mean_s']:.0f}",
                    _collected_text(r),
                    train,
                ]
            )
            + " |"
        )
    return "\n".join(lines) + "\n"
