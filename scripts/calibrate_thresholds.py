"""Calibrate FIASco's distance threshold D per backbone (and dataset family) by validation.

    nice .venv/bin/python scripts/calibrate_thresholds.py
                                 [--backbones mobilenet_v2 efficientnet_lite0]

For each backbone: features of the Grocery Store *train* split (and of the procedural train
pool the ``fscil`` command uses by default: 40 classes x 15 images), then
:func:`fiasco_sim.learning.calibration.calibrate_threshold` holds out 20 % of every class,
feeds the rest to FIASco in 5 seeded class increments, and scores the held-out part for every D
of a grid relative to the median same-class nearest-neighbour distance; the largest D whose
accuracy is within ``--tolerance`` of the best is chosen. The Grocery val/test
splits are never touched. Prints the grid tables and the chosen D per backbone and dataset, for
the tables in ``fiasco_sim/perception/backbones.py``.
"""

from __future__ import annotations

import argparse
import time

from fiasco_sim.learning.calibration import calibrate_threshold
from fiasco_sim.perception.backbones import load_backbone
from fiasco_sim.perception.feature_bank import feature_bank

RELATIVE_GRID = (0.5, 0.75, 1.0, 1.25, 1.5, 2.0, 3.0, 4.0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--backbones", nargs="+", default=["mobilenet_v2", "efficientnet_lite0"])
    ap.add_argument("--datasets", nargs="+", default=["grocery", "procedural"])
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--grocery-root", default=None)
    ap.add_argument("--seed", type=int, default=0, help="seed of the held-out split and increments")
    ap.add_argument(
        "--tolerance",
        type=float,
        default=0.005,
        help="accuracy within this of the best counts as a tie; ties go to the larger D "
        "(default 0.005: 2-3 of the ~530 held-out Grocery images)",
    )
    args = ap.parse_args()
    from fiasco_sim.datasets import load_dataset
    from fiasco_sim.datasets.procedural import ProceduralGrocery

    data = {}
    if "grocery" in args.datasets:
        data["grocery"] = load_dataset("grocery", "train", root=args.grocery_root)
    if "procedural" in args.datasets:
        data["procedural"] = ProceduralGrocery(40, 0).dataset("train", 15, 128)
    chosen: dict[tuple[str, str], float] = {}
    for name in args.backbones:
        bb = load_backbone(name, threads=args.threads)
        for dname, ds in data.items():
            X, y = feature_bank(ds, bb, progress=True)
            t0 = time.perf_counter()
            cal = calibrate_threshold(
                X,
                y,
                relative_grid=RELATIVE_GRID,
                random_state=args.seed,
                tolerance=args.tolerance,
                progress=True,
            )
            print(
                f"\n{name} on {dname} train (seed {args.seed}, {X.shape[0]} vectors, "
                f"reference distance {cal.reference_distance:.3f}, "
                f"{time.perf_counter() - t0:.0f}s):"
            )
            print(cal.format_table(), flush=True)
            chosen[(name, dname)] = cal.threshold
    print("\nchosen D:")
    for (name, dname), d in chosen.items():
        print(f"  {name:20s} {dname:12s} {d:.3f}")


if __name__ == "__main__":
    main()
