"""D trade-off in the episode regime (docs/reproduction.md, docs/figures/d_tradeoff.png).

Replays seeded episode-like streams (published uneven initial set, then 30 intervals of 4–9
collections of 5–9 examples, classes revisited, photos used once) on the Grocery feature bank
of the store's 81 classes: the official train split, 90:10 stratified per seed into stream
and validation (the test split is not touched). FIASco (both pseudo-exemplar rules) for every
D of the grid; the batch SVM, which does not depend on D, as a reference.

    FIASCO_THREADS=1 nice .venv/bin/python scripts/d_tradeoff.py --out docs/figures/d_tradeoff.png
"""

from __future__ import annotations

import argparse
import json

import numpy as np


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=2)
    parser.add_argument("--grid", default="6,8,10.19,12,14,17,20,24")
    parser.add_argument("--intervals", type=int, default=30)
    parser.add_argument("--out", default="docs/figures/d_tradeoff.png")
    parser.add_argument("--json", default=None, help="also write the rows here")
    args = parser.parse_args()

    from fiasco_sim.experiment.d_tradeoff import (
        choose_threshold,
        episode_regime_tradeoff,
        episode_stream,
        replay,
    )
    from fiasco_sim.experiment.features import dataset_instances, load_backbone_for
    from fiasco_sim.experiment.paper import pooled_split
    from fiasco_sim.experiment.runner import resolve
    from fiasco_sim.learning import BatchSVMClassifier, FIAScoClassifier
    from fiasco_sim.seeding import derive_rng
    from fiasco_sim.world.catalog import resolve_catalog

    run = resolve("store_grocery", [])
    inst = dataset_instances(
        resolve_catalog(run.task.world),
        run.protocol,
        load_backbone_for(run.learner),
        derive_rng(0, "d_tradeoff"),
    )
    X, y = inst.training_pool()
    grid = [float(v) for v in args.grid.split(",")]
    rows = []
    for seed in range(args.seeds):
        tr_X, tr_y, va_X, va_y = pooled_split(
            X, y, X[:0], y[:0], derive_rng(seed, "d_tradeoff", "validation")
        )
        for rule in ("weighted", "published"):
            for r in episode_regime_tradeoff(
                tr_X,
                tr_y,
                va_X,
                va_y,
                grid,
                seeds=[seed],
                n_intervals=args.intervals,
                make=lambda d, rule=rule, seed=seed: FIAScoClassifier(
                    distance_threshold=d, n_pseudo=40, random_state=seed, pseudo_exemplars=rule
                ),
            ):
                rows.append({"learner": f"fiasco_{rule}", **r})
                print(json.dumps(rows[-1]), flush=True)
        stream = episode_stream(tr_X, tr_y, seed, n_intervals=args.intervals)
        rows.append(
            {
                "learner": "svm",
                "D": float("nan"),
                "seed": float(seed),
                **replay(BatchSVMClassifier(), stream, va_X, va_y),
            }
        )
        print(json.dumps(rows[-1]), flush=True)
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(rows, fh, indent=1)
    plot(rows, grid, args.out)
    for rule in ("weighted", "published"):
        sub = [r for r in rows if r["learner"] == f"fiasco_{rule}"]
        d = choose_threshold(sub, 0.01)
        at = [r for r in sub if r["D"] == d]
        print(
            f"fiasco_{rule}: chosen D = {d}, "
            f"mean cluster weight {np.mean([r['mean_cluster_weight'] for r in at]):.2f}, "
            f"singleton share {np.mean([r['singleton_fraction'] for r in at]):.3f}"
        )


def plot(rows: list[dict], grid: list[float], out: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(14, 4))
    svm = [r for r in rows if r["learner"] == "svm"]
    for learner, style in (("fiasco_weighted", "o-"), ("fiasco_published", "s--")):
        sub = [r for r in rows if r["learner"] == learner]
        for ax, key, scale in (
            (axes[0], "average_incremental_accuracy", 100),
            (axes[1], "n_clusters", 1),
            (axes[2], "train_time_per_update_s", 1),
        ):
            m = [np.mean([r[key] for r in sub if r["D"] == d]) * scale for d in grid]
            ax.plot(grid, m, style, label=learner.replace("_", " "))
        share = [np.mean([r["singleton_fraction"] for r in sub if r["D"] == d]) for d in grid]
        for d, a, s in zip(
            grid,
            [
                np.mean([r["average_incremental_accuracy"] for r in sub if r["D"] == d]) * 100
                for d in grid
            ],
            share,
            strict=True,
        ):
            if learner == "fiasco_weighted":
                axes[0].annotate(
                    f"{100 * s:.0f}%", (d, a), textcoords="offset points", xytext=(0, 6), fontsize=7
                )
    for ax, key, scale in (
        (axes[0], "average_incremental_accuracy", 100),
        (axes[1], "stored_vectors", 1),
        (axes[2], "train_time_per_update_s", 1),
    ):
        ax.axhline(
            np.mean([r[key] for r in svm]) * scale, color="k", lw=1, ls=":", label="batch SVM"
        )
        ax.set_xlabel("D")
    axes[0].set_ylabel("avg. incremental accuracy % (labels: singleton share)")
    axes[1].set_ylabel("memory: clusters (FIASco) | stored vectors (SVM)")
    axes[2].set_ylabel("train s / update")
    axes[0].legend(fontsize=8)
    fig.suptitle("D in the episode regime (Grocery, mobilenet_v2, 81 classes; seed means)")
    fig.tight_layout()
    fig.savefig(out, dpi=110)


if __name__ == "__main__":
    main()
