#!/usr/bin/env python
"""What a cluster-statistic strategy reads at each ranking: a trace of one run, and its table.

    .venv/bin/python scripts/acs_trace.py run TASK [--set KEY=VALUE ...] --csv OUT.csv
    .venv/bin/python scripts/acs_trace.py table OUT.csv [OUT.csv ...]

``run`` runs one episode of TASK (``--set`` as for ``fiasco-sim run``) and, at every ACS
ranking, writes per seen class its examples (class weight), clusters, mean cluster variance
(singletons count 0), share of singleton clusters and place in the ordering: one CSV row per
ranking and class. The episode is unchanged (the ranking is read, not altered; the run's
average incremental accuracy is printed to check it against the sweep's record).

``table`` groups the traces by their ``label`` column (strategy and which clutter parts are
on, e.g. ``high_cluster_variance, clutter: occluders 0.5``) and prints, per
ranking time, the mean over the traces of: classes seen, seen classes whose variance is 0 (all
singletons), the singleton share, the Spearman correlation between a seen class's examples and
its mean cluster variance (how far the variance statistic is a count of examples) and between
its examples and its place in the ordering (negative: the classes with most examples are wanted
first), and the examples of the ten most wanted seen classes over the median seen class's.
"""

from __future__ import annotations

import argparse
import csv
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np

from fiasco_sim.world.config import ClutterConfig

FIELDS = (
    "label",
    "seed",
    "t",
    "class_id",
    "rank",
    "class_weight",
    "n_clusters",
    "mean_cluster_variance",
    "singleton_share",
)


def clutter_label(clutter: ClutterConfig) -> str:
    """``no clutter``, or which clutter parts are on and at what share (the table's groups)."""
    parts = [f"{name} {share:g}" for name, share in clutter.parts_on().items()]
    return f"clutter: {', '.join(parts)}" if parts else "no clutter"


def run(task: str, overrides: list[str], out: Path) -> int:
    from fiasco_sim.errors import FiascoError
    from fiasco_sim.experiment import episode as episode_module
    from fiasco_sim.experiment.runner import resolve, run_episode
    from fiasco_sim.storage import atomic_path

    try:
        resolved = resolve(task, overrides)
    except FiascoError as exc:
        print(f"acs_trace: error: {exc}", file=sys.stderr)
        return 2
    label = f"{resolved.learner.acs}, {clutter_label(resolved.task.world.clutter)}"
    rows: list[dict] = []
    rank = episode_module.Episode.rank

    def traced(self: episode_module.Episode) -> np.ndarray:
        ordering = rank(self)
        space = getattr(self.learner, "cluster_space_", None)
        if space is not None:
            place = {int(c): k for k, c in enumerate(ordering)}
            for c, s in space.class_statistics().items():
                rows.append(
                    {
                        "label": label,
                        "seed": resolved.seed,
                        "t": round(float(self.env.time), 3),
                        "class_id": int(c),
                        "rank": place[int(c)],
                        "class_weight": s.class_weight,
                        "n_clusters": s.n_clusters,
                        "mean_cluster_variance": s.mean_cluster_variance,
                        "singleton_share": float(np.mean(s.weights == 1)),
                    }
                )
        return ordering

    episode_module.Episode.rank = traced  # type: ignore[method-assign]
    record = run_episode(resolved)
    out.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(out) as tmp, open(tmp, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=FIELDS)
        w.writeheader()
        w.writerows(rows)
    print(
        f"{label}, seed {resolved.seed}: average incremental accuracy "
        f"{record['average_incremental_accuracy']:.6f}, {record['extra']['classes_collected']} "
        f"classes; {len(rows)} rows -> {out}"
    )
    return 0


def spearman(a: np.ndarray, b: np.ndarray) -> float:
    """Spearman's rank correlation (average ranks for ties); nan when either is constant."""
    from scipy.stats import spearmanr

    if len(a) < 3 or np.all(a == a[0]) or np.all(b == b[0]):
        return float("nan")
    return float(spearmanr(a, b).statistic)


def table(paths: list[Path]) -> int:
    per: dict[tuple[str, str, float], list[dict]] = defaultdict(list)
    for path in paths:
        with open(path, newline="") as f:
            for r in csv.DictReader(f):
                per[(r["label"], r["seed"], float(r["t"]))].append(r)
    summary: dict[tuple[str, float], list[tuple[float, ...]]] = defaultdict(list)
    for (label, _, t), rows in per.items():
        weight = np.array([float(r["class_weight"]) for r in rows])
        variance = np.array([float(r["mean_cluster_variance"]) for r in rows])
        single = np.array([float(r["singleton_share"]) for r in rows])
        place = np.array([float(r["rank"]) for r in rows])
        wanted = weight[np.argsort(place, kind="stable")[:10]]
        summary[(label, t)].append(
            (
                len(rows),
                float(np.sum(variance == 0)),
                float(single.mean()),
                spearman(weight, variance),
                spearman(weight, place),
                float(wanted.mean() / np.median(weight)),
            )
        )
    print(
        "| strategy, clutter | t (s) | runs | classes seen | seen with variance 0 | "
        "singleton share | rho(examples, variance) | rho(examples, place) | "
        "top-10 wanted: examples / median |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for (label, t), vals in sorted(summary.items()):
        v = np.array(vals, dtype=float)
        print(
            f"| {label} | {t:.0f} | {len(v)} | {v[:, 0].mean():.1f} | {v[:, 1].mean():.1f} | "
            f"{v[:, 2].mean():.2f} | {np.nanmean(v[:, 3]):+.2f} | {np.nanmean(v[:, 4]):+.2f} | "
            f"{v[:, 5].mean():.2f} |"
        )
    return 0


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="what", required=True)
    r = sub.add_parser("run", help="trace one episode")
    r.add_argument("task")
    r.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE")
    r.add_argument("--csv", type=Path, required=True)
    t = sub.add_parser("table", help="the table of traces")
    t.add_argument("csvs", nargs="+", type=Path)
    args = p.parse_args(argv)
    if args.what == "run":
        return run(args.task, args.overrides, args.csv)
    return table(args.csvs)


if __name__ == "__main__":
    sys.exit(main())
