"""Paper-style figures from run records: accuracy vs time with ±σ bands, and update cost.

Matplotlib with the non-interactive Agg backend; every figure is written atomically.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from types import ModuleType
from typing import TYPE_CHECKING

import numpy as np

from fiasco_sim.errors import FiascoError
from fiasco_sim.experiment.aggregate import (
    CONFIG_KEYS,
    config_label,
    group_records,
    varying_positions,
)
from fiasco_sim.experiment.record import curve_arrays
from fiasco_sim.storage import atomic_path

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from fiasco_sim.experiment.record import Record

#: A matplotlib colour (red, green, blue, alpha in [0, 1]).
Rgba = tuple[float, float, float, float]

_STYLE = {
    "font.family": "serif",
    "font.size": 9,
    "axes.grid": True,
    "grid.alpha": 0.3,
    "axes.spines.top": False,
    "axes.spines.right": False,
    "legend.frameon": False,
    "savefig.dpi": 200,
}


def _pyplot() -> ModuleType:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _x_axis(records: Sequence[Record], x: np.ndarray) -> tuple[np.ndarray, str]:
    unit = records[0]["curve"]["x_unit"]
    if unit == "s":
        return x / 60.0, "simulated time (min)"
    return x, "requests"


_DASHES = ("-", "--", ":", "-.")


def _line_styles(
    keys: Sequence[tuple[str, ...]], varying: Sequence[int]
) -> dict[tuple[str, ...], tuple[Rgba, str]]:
    """Colour and line style per configuration. When the learner varies together with other
    fields, the learner picks the line style and the other fields the colour, so the same
    strategy under FIASco and the batch SVM shares a colour; otherwise each configuration
    gets its own colour (tab10, then tab20 beyond ten)."""
    from matplotlib import colormaps

    learner = CONFIG_KEYS.index("learner")
    by_learner = learner in varying and len(varying) > 1
    rest = [i for i in varying if not (by_learner and i == learner)]
    colour_keys = sorted({tuple(k[i] for i in rest) for k in keys})
    learners = sorted({k[learner] for k in keys})
    cmap = colormaps["tab10" if len(colour_keys) <= 10 else "tab20"]
    out: dict[tuple[str, ...], tuple[Rgba, str]] = {}
    for k in keys:
        colour = cmap(colour_keys.index(tuple(k[i] for i in rest)) % cmap.N)
        dashes = _DASHES[learners.index(k[learner]) % len(_DASHES)] if by_learner else "-"
        out[k] = (colour, dashes)
    return out


def accuracy_figure(records: Sequence[Record], path: str | Path, title: str | None = None) -> Path:
    """Accuracy vs simulated time (or requests): mean over seeds ±1 σ, one line per
    configuration."""
    return _curve_figure(records, path, "accuracy", "test accuracy (%)", 100.0, title)


def collected_figure(records: Sequence[Record], path: str | Path, title: str | None = None) -> Path:
    """Distinct classes collected vs simulated time (or requests): mean ±1 σ per configuration
    (records without the ``classes_collected`` curve, i.e. older than it, are left out)."""
    with_curve = [r for r in records if "classes_collected" in r["curve"]]
    if not with_curve:
        raise FiascoError("no record has a classes_collected curve")
    return _curve_figure(with_curve, path, "classes_collected", "classes collected", 1.0, title)


def _curve_figure(
    records: Sequence[Record],
    path: str | Path,
    curve: str,
    ylabel: str,
    scale: float,
    title: str | None,
) -> Path:
    plt = _pyplot()
    groups = group_records(records)
    varying = varying_positions(list(groups))
    styles = _line_styles(list(groups), varying)
    with plt.rc_context(_STYLE):
        fig, ax = plt.subplots(figsize=(6.2, 3.4))
        for key, group in groups.items():
            x, values = curve_arrays(group, curve)
            xs, xlabel = _x_axis(group, x)
            mean = scale * values.mean(axis=0)
            std = scale * values.std(axis=0, ddof=1) if len(group) > 1 else np.zeros_like(mean)
            color, dashes = styles[key]
            ax.plot(
                xs,
                mean,
                lw=1.4,
                color=color,
                linestyle=dashes,
                label=f"{config_label(key, varying)} (n={len(group)})",
            )
            ax.fill_between(xs, mean - std, mean + std, color=color, alpha=0.15, lw=0)
            ax.set_xlabel(xlabel)
        ax.set_ylabel(ylabel)
        ax.set_ylim(bottom=0)
        if title:
            ax.set_title(title)
        ax.legend(fontsize=7, loc="center left", bbox_to_anchor=(1.01, 0.5))
        fig.tight_layout()
        return _save(fig, path)


def cost_figure(records: Sequence[Record], path: str | Path) -> Path:
    """Train time per update vs simulated time (or requests): FIASco vs batch SVM, mean ±1 σ."""
    plt = _pyplot()
    by_learner: dict[str, list[Record]] = {}
    for r in records:
        if r["updates"] and r["timings"]["train_times_s"]:
            by_learner.setdefault(str(r["labels"]["learner"]), []).append(r)
    with plt.rc_context(_STYLE):
        fig, ax = plt.subplots(figsize=(5.0, 3.2))
        xlabel = "update"
        for learner, group in sorted(by_learner.items()):
            # runs update only after blocks that brought data, so pool updates by their x
            points: dict[float, list[float]] = {}
            for r in group:
                for u, t in zip(r["updates"], r["timings"]["train_times_s"], strict=False):
                    points.setdefault(round(float(u["x"]), 3), []).append(float(t))
            x = np.asarray(sorted(points), dtype=float)
            mean = np.asarray([np.mean(points[k]) for k in sorted(points)])
            std = np.asarray(
                [np.std(points[k], ddof=1) if len(points[k]) > 1 else 0.0 for k in sorted(points)]
            )
            xs, xlabel = _x_axis(group, x)
            name = {"fiasco": "FIASco", "svm": "batch SVM"}.get(learner, learner)
            (line,) = ax.plot(
                xs, mean, lw=1.4, marker=".", ms=3, label=f"{name} ({len(group)} runs)"
            )
            ax.fill_between(
                xs, np.maximum(mean - std, 0), mean + std, color=line.get_color(), alpha=0.18, lw=0
            )
        ax.set_xlabel(xlabel)
        ax.set_ylabel("train time per update (s)")
        ax.set_ylim(bottom=0)
        ax.legend(fontsize=8, loc="upper left")
        fig.tight_layout()
        return _save(fig, path)


def _save(fig: Figure, path: str | Path) -> Path:
    import matplotlib.pyplot as plt

    path = Path(path)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format=path.suffix.lstrip(".") or "png", bbox_inches="tight")
    plt.close(fig)
    return path
