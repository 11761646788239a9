"""Tables, summary.csv and figures of the camera-source studies (issue 24, docs/experiments.md).

    .venv/bin/python scripts/camera_tables.py grid DIR [DIR ...] [--csv CSV]
    .venv/bin/python scripts/camera_tables.py study ROOT [--csv CSV] [--figures FOLDER]
    .venv/bin/python scripts/camera_tables.py compare BASE OTHER [--names A B] [--csv CSV]

``grid``: the DIRs hold records (``DIR/**/record.json``) of ``[camera]`` settings (resolution ×
crop padding); one row per setting, read from the records' config (the first DIR's setting is
the reference): seeds,
average incremental and final accuracy on the rendered test views and on the dataset's test
photos (mean ± 95 % CI over the seeds, t), classes collected, test views, and the paired
difference of each against the reference (same seeds).

``study``: ROOT holds records (``ROOT/**/record.json``) of the perception study, grouped by
perception (``protocol.perception``), clutter (:func:`clutter_level`: ``no``; ``yes``, all three
``world.clutter`` parts on; ``yes: occluders`` or ``yes: misplaced + mixed`` and so on when only
some are; ``, stock by items`` added with ``protocol.stock_split = "by_items"``) and learner /
strategy. Prints per cell the accuracies on both test sets,
classes collected and, for ``detected`` runs, what the field perceived (share of source-steps
whose believed class was right, share of wanted containers never perceived, seconds driven to a
wrong target); then the paired differences (same seeds) that answer the study's questions: each
strategy against uniform within a cell, detected against oracle per strategy, the batch SVM
against FIASco under uniform, each clutter level against none, each followed by its average
incremental accuracy seed by seed; then how fast each FIASco cell collects its classes (at 8 and
16 simulated minutes, over the run, the minute it has them all, the runs that end short) and
detected against oracle on those counts.
``--figures`` draws the mean curves of every cell (``curves.png``) and, for the detected
runs, what was perceived against the truth per interval (``perceived.png``).

``compare``: BASE and OTHER hold records of the same cells run two ways (a setting's
equivalence sweep, e.g. ``protocol.perception_hz`` 2 against 1); runs are paired by perception,
clutter, learner / strategy and seed. Prints per strategy both sides (mean ± 95 % CI) and OTHER
minus BASE, paired, on every metric and on what the field perceived; then each strategy's lead
over uniform on the OTHER side minus its lead on the BASE side (does the setting change the
study's answer?). ``--csv``: one row per pair, both sides.
"""

from __future__ import annotations

import argparse
import csv
from collections import defaultdict
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path

import numpy as np

from fiasco_sim.experiment.aggregate import mean_std_ci
from fiasco_sim.experiment.record import read_record
from fiasco_sim.world.config import ClutterConfig

STRATEGIES = ("low_class_weight", "uniform", "high_cluster_variance")
#: the clutter levels of the study, in table order (a level of some parts only sorts after them)
CLUTTERS = ("no", "yes", "yes, stock by items")
METRICS = (  # (column, label)
    ("aia", "AIA views"),
    ("final", "final views"),
    ("aia_photos", "AIA photos"),
    ("final_photos", "final photos"),
    ("classes", "classes"),
)


def records(folder: Path) -> list[dict]:
    """Every run record under ``folder`` (``**/record.json``)."""
    out = []
    for path in sorted(Path(folder).glob("**/record.json")):
        rec = read_record(path.parent)
        if rec is not None:
            out.append(dict(rec))
    return out


def clutter_level(clutter: dict, stock_split: str) -> str:
    """A record's clutter level: ``no``, ``yes`` (every part on) or ``yes: PART + PART`` (the
    parts that are on), with ``, stock by items`` when the stock is shared by items."""
    on = ClutterConfig(**clutter).parts_on()
    if not on:
        return "no"
    level = "yes" if len(on) == len(ClutterConfig.PARTS) else "yes: " + " + ".join(on)
    return level + (", stock by items" if stock_split == "by_items" else "")


def clutter_key(level: str) -> tuple[int, str]:
    """Table order of clutter levels: :data:`CLUTTERS` first, then the others by name."""
    return (CLUTTERS.index(level), "") if level in CLUTTERS else (len(CLUTTERS), level)


def row_of(rec: dict) -> dict:
    """The numbers of one run the tables use."""
    photos = rec["extra"].get("test_curves", {}).get("dataset_photos", {})
    config = rec["config"]
    camera = config.get("camera", {})
    perception = rec["extra"].get("perception", {}).get("total", {})
    return {
        "seed": int(rec["seed"]),
        "learner": rec["labels"]["learner"],
        "acs": rec["labels"]["acs"],
        "perception": config["protocol"].get("perception", "oracle"),
        "clutter": clutter_level(
            config["world"].get("clutter", {}), config["protocol"].get("stock_split", "none")
        ),
        "camera": (
            camera.get("crop_width"),
            camera.get("crop_height"),
            camera.get("crop_padding"),
        ),
        "aia": rec["average_incremental_accuracy"],
        "final": rec["final_accuracy"],
        "aia_photos": photos.get("average_incremental_accuracy", np.nan),
        "final_photos": photos["accuracy"][-1] if photos.get("accuracy") else np.nan,
        "classes": float(rec["extra"]["classes_collected"]),
        "n_test": int(rec["extra"].get("n_test", 0)),
        "sources_right": perception.get("share_sources_right"),
        "wanted_never": perception.get("share_wanted_never_perceived"),
        "wrong_target_s": perception.get("wrong_target_s"),
        "episode_s": rec["timings"]["episode_s"],
        "record": rec,
    }


def fmt(values: Iterable[float], scale: float = 100.0, digits: int = 1) -> str:
    """Mean ± 95 % CI half-width (t over the values), or the mean of one value."""
    v = [float(x) for x in values if x is not None and np.isfinite(x)]
    if not v:
        return "–"
    m, _, h = mean_std_ci(v)
    if len(v) > 1 and np.isfinite(h):
        return f"{scale * m:.{digits}f} ± {scale * h:.{digits}f}"
    return f"{scale * m:.{digits}f}"


def paired_by_seed(a: Sequence[dict], b: Sequence[dict], key: str) -> list[tuple[int, float]]:
    """Per seed both have, in a's order: (seed, a's ``key`` minus b's)."""
    by_seed = {r["seed"]: r[key] for r in b}
    return [(r["seed"], r[key] - by_seed[r["seed"]]) for r in a if r["seed"] in by_seed]


def paired(a: Sequence[dict], b: Sequence[dict], key: str) -> list[float]:
    """Per seed both have: a's ``key`` minus b's."""
    return [d for _, d in paired_by_seed(a, b, key)]


def per_seed(pairs: Sequence[tuple[int, float]], scale: float = 100.0) -> str:
    """A paired difference seed by seed: mean ± 95 % CI, how many seeds are positive, and each
    seed's value in seed order (the brackets of the docs' paired tables)."""
    ordered = sorted(pairs)
    values = ", ".join(f"{scale * d:+.1f}" for _, d in ordered)
    positive = sum(d > 0 for _, d in ordered)
    m, _, h = mean_std_ci([d for _, d in ordered])
    return f"{scale * m:+.1f} ± {scale * h:.1f} ({positive} of {len(ordered)}) [{values}]"


def lead(a: Sequence[dict], b: Sequence[dict]) -> list[dict]:
    """Per seed both have: a row of a's metrics minus b's (a strategy's lead over another)."""
    by_seed = {r["seed"]: r for r in b}
    return [
        {"seed": r["seed"], **{k: r[k] - by_seed[r["seed"]][k] for k, _ in METRICS}}
        for r in a
        if r["seed"] in by_seed
    ]


def grid(folders: Sequence[Path], csv_path: Path | None) -> None:
    by_setting: dict[tuple, list[dict]] = defaultdict(list)
    for folder in folders:  # a setting's seeds may lie in several folders
        for rec in records(folder):
            row = row_of(rec)
            by_setting[row["camera"]].append(row)
    groups = list(by_setting.items())  # in the order first met: the first is the reference
    print(
        "| crop render (w × h) | padding | seeds | test views | "
        + " | ".join(label for _, label in METRICS)
        + " |"
    )
    print("|---|---|---|---|" + "---|" * len(METRICS))
    base = groups[0][1]
    out_rows = []
    for (w, h, pad), rows in groups:
        cells = [
            fmt(r[k] for r in rows) if k != "classes" else fmt((r[k] for r in rows), 1.0)
            for k, _ in METRICS
        ]
        views = sorted({r["n_test"] for r in rows})
        print(
            f"| {w} × {h} | {pad} | {len(rows)} | {'/'.join(map(str, views))} | "
            + " | ".join(cells)
            + " |"
        )
        out = {"crop_width": w, "crop_height": h, "crop_padding": pad, "seeds": len(rows)}
        for k, _ in METRICS:
            m, _, ci = mean_std_ci([r[k] for r in rows])
            d = paired(rows, base, k)
            dm, _, dci = mean_std_ci(d) if d else (np.nan, np.nan, np.nan)
            out |= {f"{k}_mean": m, f"{k}_ci95": ci, f"{k}_vs_first": dm, f"{k}_vs_first_ci95": dci}
        out_rows.append(out)
    print(
        f"\npaired against {base[0]['camera'][0]} × {base[0]['camera'][1]}, padding "
        f"{base[0]['camera'][2]} (same seeds), points:"
    )
    print("| crop render | padding | " + " | ".join(label for _, label in METRICS) + " |")
    print("|---|---|" + "---|" * len(METRICS))
    for (w, h, pad), rows in groups[1:]:
        cells = [fmt(paired(rows, base, k), 1.0 if k == "classes" else 100.0) for k, _ in METRICS]
        print(f"| {w} × {h} | {pad} | " + " | ".join(cells) + " |")
    if csv_path is not None:
        write_csv(csv_path, out_rows)


def write_csv(path: Path, rows: list[dict]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    keys = list(dict.fromkeys(k for r in rows for k in r))
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=keys)
        w.writeheader()
        for r in rows:
            w.writerow({k: (f"{v:.6f}" if isinstance(v, float) else v) for k, v in r.items()})


def clutter_name(clutter: str) -> str:
    """A clutter level in words: ``no clutter``, ``clutter``, ``clutter, stock by items``."""
    return "no clutter" if clutter == "no" else "clutter" + clutter[len("yes") :]


def cell_name(perception: str, clutter: str) -> str:
    return f"{perception}, {clutter_name(clutter)}"


def study(root: Path, csv_path: Path | None, figures: Path | None) -> None:
    rows = [row_of(r) for r in records(root)]
    cells: dict[tuple[str, str], dict[tuple[str, str], list[dict]]] = defaultdict(
        lambda: defaultdict(list)
    )
    for r in rows:
        cells[(r["perception"], r["clutter"])][(r["learner"], r["acs"])].append(r)
    order = sorted(cells, key=lambda c: (clutter_key(c[1]), c[0] != "oracle"))
    levels = sorted({c[1] for c in order}, key=clutter_key)
    print(
        "| perception | clutter | learner / strategy | seeds | "
        + " | ".join(label for _, label in METRICS)
        + " | sources right % | wanted never perceived % | s to a wrong target | episode s |"
    )
    print("|---|---|---|---|" + "---|" * len(METRICS) + "---|---|---|---|")
    out_rows = []
    for cell in order:
        for (learner, acs), runs in sorted(cells[cell].items(), key=lambda kv: _rank(kv[0])):
            m = [fmt((r[k] for r in runs), 1.0 if k == "classes" else 100.0) for k, _ in METRICS]
            det = (
                [
                    fmt(r["sources_right"] for r in runs),
                    fmt(r["wanted_never"] for r in runs),
                    fmt((r["wrong_target_s"] for r in runs), 1.0, 0),
                ]
                if cell[0] == "detected"
                else ["–", "–", "–"]
            )
            print(
                f"| {cell[0]} | {cell[1]} | {learner} / {acs} | {len(runs)} | "
                + " | ".join(m + det)
                + f" | {fmt((r['episode_s'] for r in runs), 1.0, 0)} |"
            )
            out = {
                "perception": cell[0],
                "clutter": cell[1],
                "learner": learner,
                "acs": acs,
                "seeds": len(runs),
            }
            for k in (
                "aia",
                "final",
                "aia_photos",
                "final_photos",
                "classes",
                "sources_right",
                "wanted_never",
                "wrong_target_s",
                "episode_s",
            ):
                v = [r[k] for r in runs if r[k] is not None]
                mm, _, ci = mean_std_ci(v) if v else (np.nan, np.nan, np.nan)
                out |= {f"{k}_mean": mm, f"{k}_ci95": ci}
            out_rows.append(out)
    fiasco = {c: {a: cells[c].get(("fiasco", a), []) for a in STRATEGIES} for c in order}

    def diff_table(title: str, pairs: list[tuple[str, list[dict], list[dict]]]) -> None:
        print(f"\n{title}")
        print("| comparison | seeds | " + " | ".join(label for _, label in METRICS) + " |")
        print("|---|---|" + "---|" * len(METRICS) + "")
        seeds = []
        for name, a, b in pairs:
            if not a or not b:
                continue
            d = [fmt(paired(a, b, k), 1.0 if k == "classes" else 100.0) for k, _ in METRICS]
            aia = paired_by_seed(a, b, "aia")
            print(f"| {name} | {len(aia)} | " + " | ".join(d) + " |")
            seeds.append(f"- {name}: {per_seed(aia)}")
        print("per seed, AIA views (points; positive of the seeds; seeds in order):")
        print("\n".join(seeds))

    diff_table(
        "paired: each strategy minus uniform, per cell (points; classes: classes)",
        [
            (f"{cell_name(*c)}: {a} − uniform", fiasco[c][a], fiasco[c]["uniform"])
            for c in order
            for a in STRATEGIES
            if a != "uniform"
        ],
    )
    diff_table(
        "paired: detected minus oracle (what perception costs), per strategy",
        [
            (
                f"{clutter_name(cl)}: {a}",
                fiasco[("detected", cl)][a],
                fiasco[("oracle", cl)][a],
            )
            for cl in levels
            if ("detected", cl) in fiasco and ("oracle", cl) in fiasco
            for a in STRATEGIES
        ],
    )
    diff_table(
        "paired: a strategy's lead over uniform with the detected field minus its lead with the "
        "oracle field (what perception takes from the strategy)",
        [
            (
                f"{clutter_name(cl)}: {a} − uniform",
                lead(fiasco[("detected", cl)][a], fiasco[("detected", cl)]["uniform"]),
                lead(fiasco[("oracle", cl)][a], fiasco[("oracle", cl)]["uniform"]),
            )
            for cl in levels
            if ("detected", cl) in fiasco and ("oracle", cl) in fiasco
            for a in STRATEGIES
            if a != "uniform"
        ],
    )
    diff_table(
        "paired: the batch SVM under uniform minus FIASco under uniform, per cell",
        [
            (cell_name(*c), cells[c].get(("svm", "uniform"), []), fiasco[c]["uniform"])
            for c in order
        ],
    )
    diff_table(
        "paired: clutter minus none, per clutter level, perception and strategy",
        [
            (
                f"{p}: {a}" if cl == "yes" else f"{p}, {clutter_name(cl)}: {a}",
                fiasco[(p, cl)][a],
                fiasco[(p, "no")][a],
            )
            for cl in levels
            if cl != "no"
            for p in ("oracle", "detected")
            if (p, cl) in fiasco and (p, "no") in fiasco
            for a in STRATEGIES
        ],
    )
    classes_over_time(fiasco, order, levels)
    if csv_path is not None:
        write_csv(
            csv_path,
            out_rows
            + [
                {
                    "perception": r["perception"],
                    "clutter": r["clutter"],
                    "learner": r["learner"],
                    "acs": r["acs"],
                    "seed": r["seed"],
                    "aia": r["aia"],
                    "final": r["final"],
                    "aia_photos": r["aia_photos"],
                    "final_photos": r["final_photos"],
                    "classes": r["classes"],
                    "sources_right": r["sources_right"],
                    "wanted_never": r["wanted_never"],
                    "wrong_target_s": r["wrong_target_s"],
                    "episode_s": r["episode_s"],
                }
                for r in sorted(
                    rows,
                    key=lambda r: (
                        clutter_key(r["clutter"]),
                        r["perception"],
                        r["learner"],
                        r["acs"],
                        r["seed"],
                    ),
                )
            ],
        )
    if figures is not None:
        draw_curves(cells, order, figures / "curves.png")
        draw_perceived(cells, figures / "perceived.png")


#: the simulated minutes at which :func:`classes_over_time` counts the classes collected
CLASS_MINUTES = (8, 16)


def classes_curve(row: dict) -> tuple[np.ndarray, np.ndarray]:
    """A run's evaluation times (simulated minutes) and classes collected at each."""
    curve = row["record"]["curve"]
    return np.asarray(curve["x"], float) / 60.0, np.asarray(curve["classes_collected"], float)


def classes_at(row: dict, minute: float) -> float:
    """Classes collected at the evaluation nearest ``minute``."""
    x, y = classes_curve(row)
    return float(y[np.argmin(np.abs(x - minute))])


def classes_over_hour(row: dict) -> float:
    """Classes collected, averaged over the evaluations after the start."""
    return float(classes_curve(row)[1][1:].mean())


def minute_all(row: dict, total: float) -> float | None:
    """The first evaluation's minute (rounded) at which the run has ``total`` classes, or None."""
    x, y = classes_curve(row)
    reached = np.flatnonzero(y >= total)
    return float(round(x[reached[0]])) if reached.size else None


def classes_over_time(
    fiasco: dict[tuple[str, str], dict[str, list[dict]]], order: list, levels: list
) -> None:
    """How fast each FIASco cell collects its classes: at :data:`CLASS_MINUTES`, the range
    over the seeds at the last of them, the average over the run, the minute a run first has
    all (the most classes any run of the study collects) and the runs that end short; then
    detected minus oracle, paired."""
    runs = [r for c in order for group in fiasco[c].values() for r in group]
    if not runs:
        return
    total = max(r["classes"] for r in runs)
    last = CLASS_MINUTES[-1]
    print(
        f"\nclasses collected over time, FIASco (all = {total:.0f}, the most any run collects; "
        "mean ± 95 % CI; minute all: median (lowest–highest) of the runs that get there)"
    )
    print(
        "| perception | clutter | strategy | "
        + " | ".join(f"at {m} min" for m in CLASS_MINUTES)
        + f" | at {last} min, lowest–highest | over the run | minute all | end short of all |"
    )
    print("|---|---|---|" + "---|" * (len(CLASS_MINUTES) + 4))
    for cell in order:
        for acs in STRATEGIES:
            group = fiasco[cell][acs]
            if not group:
                continue
            at = [fmt((classes_at(r, m) for r in group), 1.0) for m in CLASS_MINUTES]
            span = [classes_at(r, last) for r in group]
            reach = [m for m in (minute_all(r, total) for r in group) if m is not None]
            when = (
                f"{np.median(reach):.0f} ({min(reach):.0f}–{max(reach):.0f})" if reach else "never"
            )
            if 0 < len(reach) < len(group):
                when += f", {len(group) - len(reach)} never"
            short = ", ".join(f"{r['classes']:.0f}" for r in group if r["classes"] < total) or "–"
            print(
                f"| {cell[0]} | {cell[1]} | {acs} | "
                + " | ".join(at)
                + f" | {min(span):.0f}–{max(span):.0f} | "
                + f"{fmt((classes_over_hour(r) for r in group), 1.0)} | {when} | {short} |"
            )
    measures: list[tuple[str, Callable[[dict], float]]] = [
        (f"at {m} min", lambda r, m=m: classes_at(r, m)) for m in CLASS_MINUTES
    ]
    measures.append(("over the run", classes_over_hour))
    print("detected minus oracle, classes, paired (positive of the seeds; seeds in order):")
    for cl in levels:
        if ("detected", cl) not in fiasco or ("oracle", cl) not in fiasco:
            continue
        for acs in STRATEGIES:
            det, ora = fiasco[("detected", cl)][acs], fiasco[("oracle", cl)][acs]
            if not det or not ora:
                continue
            for label, measure in measures:
                d = paired_by_seed(
                    [{"seed": r["seed"], "n": measure(r)} for r in det],
                    [{"seed": r["seed"], "n": measure(r)} for r in ora],
                    "n",
                )
                print(f"- {clutter_name(cl)}: {acs}, {label}: {per_seed(d, 1.0)}")


def _rank(key: tuple[str, str]) -> tuple[int, int]:
    learner, acs = key
    return (learner != "fiasco", STRATEGIES.index(acs) if acs in STRATEGIES else 9)


COLOURS = {
    "low_class_weight": "tab:red",
    "uniform": "tab:grey",
    "high_cluster_variance": "tab:blue",
}


def draw_curves(cells: dict, order: list, path: Path) -> None:
    """Mean accuracy (rendered views, solid; dataset photos, dotted) over simulated minutes, one
    panel per cell: perception across, clutter down."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    perceptions = [p for p in ("oracle", "detected") if any(c[0] == p for c in order)]
    clutters = sorted({k[1] for k in order}, key=clutter_key)
    fig, axes = plt.subplots(
        len(clutters),
        len(perceptions),
        figsize=(4.6 * len(perceptions), 3.4 * len(clutters)),
        sharey=True,
        squeeze=False,
    )
    for i, clutter in enumerate(clutters):
        for j, perception in enumerate(perceptions):
            ax, cell = axes[i, j], (perception, clutter)
            for (learner, acs), runs in sorted(
                cells.get(cell, {}).items(), key=lambda kv: _rank(kv[0])
            ):
                x = np.asarray(runs[0]["record"]["curve"]["x"], float) / 60.0
                views = np.mean([r["record"]["curve"]["accuracy"] for r in runs], axis=0)
                photos = np.mean(
                    [
                        r["record"]["extra"]["test_curves"]["dataset_photos"]["accuracy"]
                        for r in runs
                    ],
                    axis=0,
                )
                style = "-" if learner == "fiasco" else "--"
                colour = COLOURS.get(acs, "k") if learner == "fiasco" else "k"
                label = acs if learner == "fiasco" else f"{learner} / {acs}"
                ax.plot(x, 100 * views, style, color=colour, label=f"{label} ({len(runs)})")
                ax.plot(x, 100 * photos, ":", color=colour)
            ax.set_title(cell_name(*cell), fontsize=10)
            ax.grid(alpha=0.3)
            if i == len(clutters) - 1:
                ax.set_xlabel("simulated minutes")
            if j == 0:
                ax.set_ylabel("accuracy %")
            ax.legend(fontsize=7, title="solid: rendered views, dotted: photos", title_fontsize=7)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    print(f"figure: {path}")


def draw_perceived(cells: dict, path: Path) -> None:
    """Detected runs, per interval: share of the field's source-steps whose believed class was
    right, share of known containers believed right, share of wanted containers never
    perceived (mean over the FIASco runs of each strategy)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    detected = [c for c in cells if c[0] == "detected"]
    if not detected:
        return
    keys = (
        ("share_sources_right", "field sources believed right"),
        ("known_right_share", "known containers believed right"),
        ("share_wanted_never_perceived", "wanted containers never perceived"),
    )
    fig, axes = plt.subplots(
        len(detected), len(keys), figsize=(12, 3.2 * len(detected)), squeeze=False
    )
    for i, cell in enumerate(sorted(detected, key=lambda c: clutter_key(c[1]))):
        for acs in STRATEGIES:
            runs = cells[cell].get(("fiasco", acs), [])
            if not runs:
                continue
            for j, (key, title) in enumerate(keys):
                series = []
                for r in runs:
                    per = r["record"]["extra"]["perception"]["per_interval"]
                    if key == "known_right_share":
                        v = [
                            p["known_right"] / p["known_containers"]
                            if p["known_containers"]
                            else np.nan
                            for p in per
                        ]
                    else:
                        v = [np.nan if p[key] is None else p[key] for p in per]
                    series.append(v)
                y = 100 * np.nanmean(np.array(series, float), axis=0)
                axes[i, j].plot(np.arange(1, len(y) + 1), y, color=COLOURS[acs], label=acs)
                axes[i, j].set_title(f"{cell_name(*cell)}:\n{title}", fontsize=9)
                axes[i, j].set_xlabel("interval")
                axes[i, j].set_ylim(0, 100)
                axes[i, j].grid(alpha=0.3)
    axes[0, 0].set_ylabel("%")
    axes[0, 0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    print(f"figure: {path}")


#: the perceived-field and time columns ``compare`` adds to :data:`METRICS` (column, label, scale)
FIELD_METRICS = (
    ("sources_right", "sources right %", 100.0),
    ("wanted_never", "wanted never perceived %", 100.0),
    ("wrong_target_s", "s to a wrong target", 1.0),
    ("episode_s", "episode s", 1.0),
)


def compare(base: Path, other: Path, names: Sequence[str], csv_path: Path | None) -> None:
    """Pair the runs of ``other`` with those of ``base`` (same cell, strategy and seed)."""

    def keyed(root: Path) -> dict[tuple, dict]:
        out: dict[tuple, dict] = {}
        for rec in records(root):
            r = row_of(rec)
            out[(r["perception"], r["clutter"], r["learner"], r["acs"], r["seed"])] = r
        return out

    a, b = keyed(base), keyed(other)
    common = sorted(set(a) & set(b), key=lambda k: (k[0], clutter_key(k[1]), k[2], k[3], k[4]))
    if not common:
        raise SystemExit(f"camera_tables: error: no run of {other} pairs with one of {base}")
    cols = [(k, label, 1.0 if k == "classes" else 100.0) for k, label in METRICS] + list(
        FIELD_METRICS
    )
    groups: dict[tuple, list[tuple]] = defaultdict(list)
    for k in common:
        groups[k[:4]].append(k)
    na, nb = names
    print(f"{nb} against {na}: {len(common)} pairs")
    print("| cell | learner / strategy | seeds | " + " | ".join(lab for _, lab, _ in cols) + " |")
    print("|---|---|---|" + "---|" * len(cols))
    for g, keys in groups.items():
        for side, rows in ((na, [a[k] for k in keys]), (nb, [b[k] for k in keys])):
            cells = [fmt((r[c] for r in rows), scale) for c, _, scale in cols]
            print(
                f"| {cell_name(g[0], g[1])}, {side} | {g[2]} / {g[3]} | {len(keys)} | "
                + " | ".join(cells)
                + " |"
            )
        diffs = [
            fmt(
                (b[k][c] - a[k][c] for k in keys if b[k][c] is not None and a[k][c] is not None),
                scale,
            )
            for c, _, scale in cols
        ]
        print(
            f"| {cell_name(g[0], g[1])}, {nb} − {na} | {g[2]} / {g[3]} | {len(keys)} | "
            + " | ".join(diffs)
            + " |"
        )
    print(f"\nlead over uniform with {nb} minus lead with {na}, paired by seed (points; classes):")
    print("| cell | comparison | seeds | " + " | ".join(lab for _, lab in METRICS) + " |")
    print("|---|---|---|" + "---|" * len(METRICS))
    for g in groups:
        if g[3] == "uniform" or (g[0], g[1], g[2], "uniform") not in groups:
            continue
        u = (g[0], g[1], g[2], "uniform")
        seeds = sorted(
            {k[4] for k in groups[g]} & {k[4] for k in groups[u]}
        )  # seeds with both strategies on both sides
        cells = []
        for c, _ in METRICS:
            d = [(b[(*g, s)][c] - b[(*u, s)][c]) - (a[(*g, s)][c] - a[(*u, s)][c]) for s in seeds]
            cells.append(fmt(d, 1.0 if c == "classes" else 100.0))
        print(
            f"| {cell_name(g[0], g[1])} | {g[3]} − uniform | {len(seeds)} | "
            + " | ".join(cells)
            + " |"
        )
    if csv_path is not None:
        out_rows = []
        for k in common:
            row: dict = dict(
                zip(("perception", "clutter", "learner", "acs", "seed"), k, strict=True)
            )
            for c, _, _ in cols:
                row[f"{c}_{na}"] = a[k][c]
                row[f"{c}_{nb}"] = b[k][c]
            out_rows.append(row)
        write_csv(csv_path, out_rows)
        print(f"pairs: {csv_path}")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="what", required=True)
    g = sub.add_parser("grid", help="the resolution × crop-padding grid")
    g.add_argument("folders", nargs="+", type=Path)
    g.add_argument("--csv", type=Path)
    s = sub.add_parser("study", help="the perception × clutter × strategy study")
    s.add_argument("root", type=Path)
    s.add_argument("--csv", type=Path)
    s.add_argument("--figures", type=Path)
    c = sub.add_parser("compare", help="the same cells run two ways, paired by seed")
    c.add_argument("base", type=Path)
    c.add_argument("other", type=Path)
    c.add_argument("--names", nargs=2, default=("base", "other"), metavar=("BASE", "OTHER"))
    c.add_argument("--csv", type=Path)
    args = p.parse_args()
    if args.what == "grid":
        grid(args.folders, args.csv)
    elif args.what == "compare":
        compare(args.base, args.other, args.names, args.csv)
    else:
        study(args.root, args.csv, args.figures)


if __name__ == "__main__":
    main()
