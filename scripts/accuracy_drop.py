"""Why accuracy falls after the first interval if 81 classes start one-shot (docs/reproduction.md).

Offline, on the store_grocery feature bank (official split): train on one photo of each of the
81 classes, then add 9 photos of each of 10 random classes (about the first interval's 92 examples
of 10 classes), and compare test accuracy before and after — over all classes, over the 10 collected
classes and over the 71 others — for the batch SVM (C = 1 and 0.01, with and without class-balanced
weights), FIASco and the nearest class mean, which has no SVM at all; and, as a control, the batch
SVM given as many new examples spread evenly over all classes.

    FIASCO_THREADS=1 nice -n 10 .venv/bin/python scripts/accuracy_drop.py
"""

from __future__ import annotations

import warnings

import numpy as np


def main() -> None:
    from sklearn.svm import SVC

    from fiasco_sim.experiment.features import dataset_instances, load_backbone_for
    from fiasco_sim.experiment.runner import resolve
    from fiasco_sim.learning import BatchSVMClassifier, FIAScoClassifier, NearestClassMeanClassifier
    from fiasco_sim.seeding import derive_rng
    from fiasco_sim.world.catalog import resolve_catalog

    warnings.filterwarnings("ignore")
    run = resolve("store_grocery", [])
    inst = dataset_instances(
        resolve_catalog(run.task.world),
        run.protocol,
        load_backbone_for(run.learner),
        derive_rng(0, "episode", "instances"),
    )
    rng = np.random.default_rng(0)
    X0 = np.concatenate([inst.draw(c, 1) for c in inst.classes])
    y0 = inst.classes.copy()
    collected = rng.choice(inst.classes, 10, replace=False)
    X1 = np.concatenate([inst.draw(c, 9) for c in collected])
    y1 = np.repeat(collected, 9)
    Xt, yt = inst.test_X, inst.test_y
    mask = np.isin(yt, collected)

    def line(name: str, before: np.ndarray, after: np.ndarray) -> None:
        parts = [
            f"{100 * np.mean(p[m] == yt[m]):5.1f}"
            for p in (before, after)
            for m in (slice(None), mask, ~mask)
        ]
        print(
            f"| {name} | {parts[0]} → {parts[3]} | {parts[1]} → {parts[4]} | "
            f"{parts[2]} → {parts[5]} |"
        )

    print("| learner | all 81 classes % | the 10 collected % | the 71 others % |")
    print("|---|---|---|---|")
    for name, make in (
        ("batch SVM (C = 1)", BatchSVMClassifier),
        ("FIASco (D = 10.19, N_P = 40)", lambda: FIAScoClassifier(10.19, 40, random_state=0)),
        ("nearest class mean", NearestClassMeanClassifier),
    ):
        m = make().fit(X0, y0)
        before = m.predict(Xt)
        m.partial_fit(X1, y1)
        line(name, before, m.predict(Xt))
    # the control: as many new examples (90), spread evenly over the 81 classes (+9 at random)
    spread = np.concatenate([inst.classes, rng.choice(inst.classes, 9, replace=False)])
    Xs = np.concatenate([inst.draw(c, 1) for c in spread])
    m = BatchSVMClassifier().fit(X0, y0)
    before = m.predict(Xt)
    m.partial_fit(Xs, spread)
    line("batch SVM, the 90 new examples spread over all classes", before, m.predict(Xt))
    XA, yA = np.concatenate([X0, X1]), np.concatenate([y0, y1])
    for C in (1.0, 0.01):
        for cw in (None, "balanced"):
            before = SVC(kernel="linear", C=C, class_weight=cw).fit(X0, y0).predict(Xt)
            after = SVC(kernel="linear", C=C, class_weight=cw).fit(XA, yA).predict(Xt)
            line(f"SVC(linear, C = {C}, class_weight = {cw})", before, after)


if __name__ == "__main__":
    main()
