"""Benchmark the procedural grocery generator: speed, and how hard its classes are to learn.

    .venv/bin/python scripts/bench_procedural.py [--learn] [--n-classes 40] [--train 15] [--test 10]

Speed: images/s on one core (median of 5 runs). ``--learn``: linear SVM accuracy on colour
histograms and (if its weights are installed) on ImageNet backbone features, for fine and coarse
labels -- fine accuracy should be clearly above chance but well below coarse accuracy.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402
from sklearn.preprocessing import StandardScaler  # noqa: E402
from sklearn.svm import LinearSVC  # noqa: E402

from fiasco_sim.datasets.procedural import ProceduralGrocery  # noqa: E402
from fiasco_sim.errors import FiascoError  # noqa: E402


def _rate(fn, n: int, runs: int = 5) -> float:
    rates = []
    for _ in range(runs):
        t = time.perf_counter()
        for i in range(n):
            fn(i)
        rates.append(n / (time.perf_counter() - t))
    return statistics.median(rates)


def _hist(img: np.ndarray) -> np.ndarray:
    q = (img // 32).astype(np.int64)
    h = np.bincount((q[..., 0] * 64 + q[..., 1] * 8 + q[..., 2]).ravel(), minlength=512).astype(
        np.float32
    )
    return np.sqrt(h / h.sum())


def _svm_acc(xtr, ytr, xte, yte) -> float:
    sc = StandardScaler().fit(xtr)
    clf = LinearSVC(C=0.1, max_iter=5000).fit(sc.transform(xtr), ytr)
    return float((clf.predict(sc.transform(xte)) == yte).mean())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--learn", action="store_true")
    ap.add_argument("--n-classes", type=int, default=40)
    ap.add_argument("--train", type=int, default=15)
    ap.add_argument("--test", type=int, default=10)
    ap.add_argument("--backbone", default="mobilenet_v2")
    args = ap.parse_args()
    g = ProceduralGrocery(120, seed=0)
    print("| what | rate (median of 5, 1 core, shared noisy machine) |\n|---|---|")
    print(f"| image 128x128 | {_rate(lambda i: g.image(i % 120, i, 128), 200):.0f} /s |")
    print(f"| image 224x224 | {_rate(lambda i: g.image(i % 120, i, 224), 100):.0f} /s |")
    print(f"| texture 256x256 | {_rate(lambda i: g.texture(i % 120, i, (256, 256)), 100):.0f} /s |")
    if not args.learn:
        return
    gen = ProceduralGrocery(args.n_classes, seed=0)
    tr, te = gen.dataset("train", args.train), gen.dataset("test", args.test)
    imgs_tr = [tr.load(i) for i in range(len(tr))]
    imgs_te = [te.load(i) for i in range(len(te))]
    feats = {
        "colour histogram": (
            np.stack([_hist(x) for x in imgs_tr]),
            np.stack([_hist(x) for x in imgs_te]),
        )
    }
    try:
        import torch

        torch.set_num_threads(1)
        from fiasco_sim.perception.backbones import load_backbone

        bb = load_backbone(args.backbone, threads=1)

        class _L:
            def __init__(self, xs):
                self.xs = xs

            def __len__(self):
                return len(self.xs)

            def load(self, i):
                return self.xs[i]

        feats[f"{args.backbone} features"] = (
            bb.extract(_L(imgs_tr), progress=True),
            bb.extract(_L(imgs_te), progress=True),
        )
    except (FiascoError, ImportError) as exc:
        print(f"(backbone skipped: {exc})")
    chance_f, chance_c = 1 / gen.n_classes, 1 / gen.n_coarse
    print(
        f"\n{gen.n_classes} fine / {gen.n_coarse} coarse classes, "
        f"{args.train} train + {args.test} test photos per class"
    )
    print(
        f"| features | fine acc (chance {chance_f:.3f}) | coarse acc (chance {chance_c:.3f}) | "
        "fine errors within the right coarse class |"
    )
    print("|---|---|---|---|")
    for name, (xtr, xte) in feats.items():
        sc = StandardScaler().fit(xtr)
        clf = LinearSVC(C=0.1, max_iter=5000).fit(sc.transform(xtr), tr.labels)
        pred = clf.predict(sc.transform(xte))
        fine = float((pred == te.labels).mean())
        wrong = pred != te.labels
        within = (
            float((gen.coarse_labels[pred[wrong]] == te.coarse_labels[wrong]).mean())
            if wrong.any()
            else 0.0
        )
        coarse = _svm_acc(xtr, tr.coarse_labels, xte, te.coarse_labels)
        print(f"| {name} | {fine:.3f} | {coarse:.3f} | {within:.2f} |")


if __name__ == "__main__":
    main()
