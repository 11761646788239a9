"""Measure the backbones on the Grocery Store dataset: linear SVC on features of the whole
train split, accuracy on the official val and test splits (81 fine classes).

    nice .venv/bin/python scripts/measure_backbones.py [--backbones mobilenet_v2 efficientnet_lite0]

Features go through the feature-bank cache, so a second run only refits the SVCs. The
classifier is ``sklearn.svm.SVC(kernel="linear", C=1.0)`` on the raw pooled features.
``efficientnet_lite0:imagenet`` is EfficientNet-Lite0 with ImageNet mean/std instead of its
own TensorFlow input scaling (mean 127, std 128 per channel), for comparison.
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np
from sklearn.svm import SVC

from fiasco_sim.perception.backbones import IMAGENET_MEAN, IMAGENET_STD, load_backbone
from fiasco_sim.perception.feature_bank import feature_bank


def grocery(split: str, root: str | None):
    from fiasco_sim.datasets import load_dataset

    return load_dataset("grocery", split, root=root)


# Grocery fine classes with an ImageNet-1k counterpart -> that ImageNet class id
IMAGENET_TWINS = {
    "Granny-Smith": 948,
    "Banana": 954,
    "Lemon": 951,
    "Orange": 950,
    "Pineapple": 953,
    "Pomegranate": 957,
    "Cucumber": 943,
    "Brown-Cap-Mushroom": 947,
    "Green-Bell-Pepper": 945,
    "Orange-Bell-Pepper": 945,
    "Red-Bell-Pepper": 945,
    "Yellow-Bell-Pepper": 945,
}


def imagenet_check(bb, val) -> tuple[int, float, float]:
    """Top-1/top-5 ImageNet accuracy of the net's own head on val images of the twin classes."""
    ids = {val.class_names.index(n): i for n, i in IMAGENET_TWINS.items()}
    idx = [i for i, c in enumerate(val.labels) if int(c) in ids]
    want = np.array([ids[int(val.labels[i])] for i in idx])
    logits = bb.imagenet_logits([val.load(i) for i in idx])
    top5 = np.argsort(-logits, axis=1)[:, :5]
    return (
        len(idx),
        float(np.mean(top5[:, 0] == want)),
        float(np.mean((top5 == want[:, None]).any(1))),
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--backbones",
        nargs="+",
        default=["mobilenet_v2", "efficientnet_lite0", "efficientnet_lite0:imagenet"],
    )
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--grocery-root", default=None, help="default: $FIASCO_GROCERY_ROOT")
    ap.add_argument(
        "--splits",
        nargs="+",
        default=["val", "test"],
        choices=["val", "test"],
        help="evaluation splits (the train split is always extracted)",
    )
    args = ap.parse_args()
    splits = {s: grocery(s, args.grocery_root) for s in ("train", *args.splits)}
    rows = []
    for spec_name in args.backbones:
        name, _, variant = spec_name.partition(":")
        bb = load_backbone(name, threads=args.threads)
        if variant == "imagenet":
            bb.spec = dataclasses.replace(bb.spec, mean=IMAGENET_MEAN, std=IMAGENET_STD)
        t0 = time.perf_counter()
        feats = {s: feature_bank(ds, bb, progress=True) for s, ds in splits.items()}
        t_feat = time.perf_counter() - t0
        Xtr, ytr = feats["train"]
        t0 = time.perf_counter()
        svc = SVC(kernel="linear", C=1.0).fit(Xtr, ytr)
        t_fit = time.perf_counter() - t0
        acc = {s: float(np.mean(svc.predict(feats[s][0]) == feats[s][1])) for s in args.splits}
        acc = {s: acc.get(s, float("nan")) for s in ("val", "test")}
        norms = np.linalg.norm(Xtr, axis=1)
        n_twin, top1, top5 = imagenet_check(bb, grocery("val", args.grocery_root))
        print(
            f"{spec_name}: ImageNet head on {n_twin} val images of fruit/veg "
            "with an ImageNet twin: "
            f"top-1 {top1:.3f}, top-5 {top5:.3f}",
            flush=True,
        )
        rows.append((spec_name, acc["val"], acc["test"], t_feat, t_fit, float(np.median(norms))))
        print(
            f"{spec_name}: val {acc['val']:.4f} test {acc['test']:.4f} "
            f"(features {t_feat:.0f}s, fit {t_fit:.1f}s)",
            flush=True,
        )
    print("\n| backbone | val acc | test acc | feature time (s) | SVC fit (s) | median ||x|| |")
    print("|---|---|---|---|---|---|")
    for r in rows:
        val, test = (f"{100 * a:.1f} %" if np.isfinite(a) else "not measured" for a in r[1:3])
        print(f"| {r[0]} | {val} | {test} | {r[3]:.0f} | {r[4]:.1f} | {r[5]:.1f} |")


if __name__ == "__main__":
    main()
