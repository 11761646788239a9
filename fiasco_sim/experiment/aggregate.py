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
from typing import Any

import numpy as np

from fiasco_sim.storage import write_csv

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


def config_key(record: Mapping[str, Any]) -> tuple[str, ...]:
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
    records: Iterable[Mapping[str, Any]],
) -> dict[tuple[str, ...], list[Mapping[str, Any]]]:
    """Records grouped by configuration, each group sorted by seed; groups in sorted order."""
    groups: dict[tuple[str, ...], list[Mapping[str, Any]]] = {}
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


def summary_rows(records: Iterable[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """One row per configuration with the statistics of :data:`SUMMARY_FIELDS`."""
    rows = []
    for key, group in group_records(records).items():
        aia = mean_std_ci([r["average_incremental_accuracy"] for r in group])
        final = mean_std_ci([r["final_accuracy"] for r in group])
        row: dict[str, Any] = dict(zip(CONFIG_KEYS, key, strict=True))
        row.update(
            {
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
                **_collected(group),
            }
        )
        rows.append(row)
    return rows


def _collected(group: Sequence[Mapping[str, Any]]) -> dict[str, float]:
    """Mean and minimum of the distinct classes collected by the end (NaN without the curve)."""
    final = [
        r["curve"]["classes_collected"][-1] for r in group if r["curve"].get("classes_collected")
    ]
    if len(final) < len(group):
        return {"classes_collected_mean": math.nan, "classes_collected_min": math.nan}
    return {
        "classes_collected_mean": float(np.mean(final)),
        "classes_collected_min": float(min(final)),
    }


def cost_rows(records: Iterable[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """Per configuration: mean train time per update and mean wall time (machine dependent)."""
    rows = []
    for key, group in group_records(records).items():
        row: dict[str, Any] = dict(zip(CONFIG_KEYS, key, strict=True))
        row["train_time_per_update_s"] = float(
            np.mean([r["timings"]["train_time_per_update_s"] for r in group])
        )
        row["wall_time_s"] = float(np.mean([r["timings"]["wall_time_s"] for r in group]))
        row["sim_time_s"] = float(np.mean([r["sim_time_s"] for r in group]))
        rows.append(row)
    return rows


def write_summary_csv(
    path: str | Path, rows: Sequence[Mapping[str, Any]], fields: Sequence[str] = SUMMARY_FIELDS
) -> Path:
    """Write rows as CSV atomically (floats with 6 decimals, so reruns compare byte for byte)."""
    return write_csv(path, rows, fields)


def pct(mean: float, half: float) -> str:
    """``71.3 ± 2.1`` in percent (``71.3`` when the interval is undefined)."""
    if math.isnan(mean):
        return "–"
    if math.isnan(half):
        return f"{100 * mean:.1f}"
    return f"{100 * mean:.1f} ± {100 * half:.1f}"


def _collected_text(row: Mapping[str, Any]) -> str:
    mean, low = row["classes_collected_mean"], row["classes_collected_min"]
    return "–" if math.isnan(mean) else f"{mean:.1f} ({low:.0f})"


def markdown_table(
    rows: Sequence[Mapping[str, Any]], costs: Sequence[Mapping[str, Any]] | None = None
) -> str:
    """The summary as a markdown table: AIA and final accuracy (% ± 95 % CI) per configuration."""
    cost_by_key = {tuple(c[k] for k in CONFIG_KEYS): c for c in (costs or [])}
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
        cost = cost_by_key.get(tuple(r[k] for k in CONFIG_KEYS))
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
