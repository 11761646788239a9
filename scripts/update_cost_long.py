"""Update cost over a long episode-like stream, offline (docs/reproduction.md).

Replays one seeded episode-like stream (scripts/d_tradeoff.py's: published initial set, then
N intervals of 4–9 collections of 5–9 examples, photos used once) on the Grocery feature
bank of the store's 81 classes and times every update of FIASco (both pseudo-exemplar rules,
at D) and of the batch SVM retrain. CPU seconds of the process (load-independent) and wall;
the figure is docs/figures/update_cost_long.png.

    FIASCO_THREADS=1 nice .venv/bin/python scripts/update_cost_long.py --intervals 90 --D 10.19
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--intervals", type=int, default=90)
    parser.add_argument("--D", type=float, default=10.19)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", default="docs/figures/update_cost_long.png")
    parser.add_argument("--json", default=None)
    args = parser.parse_args()

    from fiasco_sim.experiment.d_tradeoff import episode_stream
    from fiasco_sim.experiment.features import dataset_instances, load_backbone_for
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
    stream = episode_stream(X, y, args.seed, n_intervals=args.intervals)
    learners = {
        "fiasco weighted": FIAScoClassifier(args.D, 40, random_state=args.seed),
        "fiasco published": FIAScoClassifier(
            args.D, 40, random_state=args.seed, pseudo_exemplars="published"
        ),
        "batch svm": BatchSVMClassifier(),
    }
    out: dict[str, dict[str, list[float]]] = {}
    for name, learner in learners.items():
        cpu, wall, n_total = [], [], []
        seen = 0
        for Xb, yb in stream.batches:
            t0, c0 = time.perf_counter(), time.process_time()
            learner.partial_fit(Xb, yb)
            wall.append(time.perf_counter() - t0)
            cpu.append(time.process_time() - c0)
            seen += Xb.shape[0]
            n_total.append(seen)
        out[name] = {"cpu_s": cpu, "wall_s": wall, "n_total": n_total}
        print(
            name,
            f"mean cpu s/update {np.mean(cpu[1:]):.3f}",
            f"last 10 {np.mean(cpu[-10:]):.3f}",
            flush=True,
        )
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(out, fh)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 3.6))
    for name, r in out.items():
        ax.plot(r["n_total"][1:], r["cpu_s"][1:], lw=1.2, label=name)
    ax.set_xlabel("examples received so far")
    ax.set_ylabel("CPU s per update")
    ax.set_title(
        f"update cost, {args.intervals} intervals offline (D = {args.D}, seed {args.seed})"
    )
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(args.out, dpi=110)


if __name__ == "__main__":
    main()
