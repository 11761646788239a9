"""Benchmark the learners: SVM solver candidates, and update time / bytes held as a run grows.

    .venv/bin/python scripts/bench_learner.py [--part solvers grocery cifar streaming]
                                              [--quick] [--threads 2]

Parts (1280-d synthetic, non-negative, CNN-like features from ``SyntheticFeatures``):

* ``solvers`` — one FIASco update at 81 classes × N_P = 40 pseudo-exemplars (3,240) + 60 new
  vectors: SVM fit time of each solver candidate on the *same* training set (median of
  ``--repeats``), test accuracy and agreement with the exact ``SVC(kernel="linear")``; then
  N_P = 10/20/40 with the default solver; then the whole update (clusters + draws + SVM).
* ``grocery`` — an interval-protocol-like run to ~3,000 examples over 81 classes (100 new
  examples of ~12 random, returning classes per update): FIASco (N_P = 40) vs batch SVM.
* ``cifar`` — CIFAR-100-like class-incremental run: 10 increments of 10 classes × 450
  examples, to 45,000 over 100 classes. FIASco with N_P = 5 (the paper's CIFAR value) and 40
  vs the batch retrain. ``--quick`` stops the batch SVM after 3 increments (13,500 examples;
  its fit at 45,000 takes minutes) and times FIASco once per increment.

* ``streaming`` — the ``grocery`` plan (81 classes, first update 100 examples of 10 classes,
  then ~100 examples of ~12 returning classes per update) for SLDA, CEC and FACT (torch on
  one thread), with NCM for reference: update wall / CPU seconds, MB held, test accuracy and
  the time to predict the 810 test vectors (CEC adapts every prototype per query).

Times are wall-clock medians on whatever machine runs this; a shared machine is noisy.
"""

from __future__ import annotations

import argparse
import copy
import os
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))


def _set_threads(n: int) -> None:
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ[var] = str(n)


CPU_TIMES: list[float] = []  # CPU seconds (all threads) of the last median_time call's runs


def median_time(fn: Callable[[], object], repeats: int) -> tuple[float, object]:
    """Median wall seconds of ``repeats`` calls (CPU seconds of each go to ``CPU_TIMES``)."""
    times, out = [], None
    CPU_TIMES.clear()
    for _ in range(repeats):
        t, c = time.perf_counter(), time.process_time()
        out = fn()
        times.append(time.perf_counter() - t)
        CPU_TIMES.append(time.process_time() - c)
    return statistics.median(times), out


def torch_ovr_l2svm(X, y, n_classes, C=1.0, warm=None, max_iter=100):  # type: ignore[no-untyped-def]
    """Candidate: one-vs-rest squared-hinge linear SVM (LinearSVC's loss) by full-batch L-BFGS in
    torch."""
    import torch

    Xt = torch.as_tensor(X, dtype=torch.float32)
    Y = -torch.ones(len(y), n_classes)
    Y[torch.arange(len(y)), torch.as_tensor(y)] = 1.0
    W = torch.zeros(X.shape[1] + 1, n_classes) if warm is None else torch.as_tensor(warm).clone()
    W.requires_grad_(True)
    Xb = torch.cat([Xt, torch.ones(len(y), 1)], 1)
    opt = torch.optim.LBFGS(
        [W], max_iter=max_iter, tolerance_grad=1e-5, line_search_fn="strong_wolfe"
    )

    def closure():  # type: ignore[no-untyped-def]
        opt.zero_grad()
        margin = torch.clamp(1 - Y * (Xb @ W), min=0)
        loss = 0.5 * (W[:-1] ** 2).sum() + C * (margin**2).sum()
        loss.backward()
        return loss

    opt.step(closure)
    return W.detach().numpy()


def bench_solvers(args: argparse.Namespace) -> None:
    import numpy as np
    from sklearn.svm import SVC

    from fiasco_sim.learning import (
        FIAScoClassifier,
        LinearSVM,
        SyntheticFeatures,
        draw_pseudo_exemplars,
    )

    gen = SyntheticFeatures(n_classes=81, dim=1280, seed=args.seed)
    rng = np.random.default_rng(args.seed)
    X_test, y_test = gen.dataset(20, rng)
    model = FIAScoClassifier(distance_threshold=args.grocery_D, n_pseudo=40, random_state=0)
    for group in np.array_split(
        rng.permutation(81), 8
    ):  # history: 8 increments of ~10 classes × 30
        y = np.repeat(group, 30)
        model.partial_fit(gen.sample(y, rng), y)
    y_new = rng.choice(81, 60)
    X_new = gen.sample(y_new, rng)
    space = copy.deepcopy(model.cluster_space_)
    space.add(X_new, y_new)
    print(
        f"\n## SVM solvers: one FIASco update, 81 classes x 40 pseudo-exemplars + 60 new "
        f"(D={args.grocery_D}, {space.n_clusters} clusters)"
    )
    results = {}
    for n_pseudo in (40, 20, 10):
        P, labels, _ = draw_pseudo_exemplars(
            space, list(range(81)), n_pseudo, np.random.default_rng(1)
        )
        X = np.concatenate([P, X_new])
        y = np.concatenate([np.repeat(np.arange(81), n_pseudo), y_new])
        results[n_pseudo] = (X, y)
    X, y = results[40]
    print(
        "| solver | SVM fit wall s (median) | CPU s (median) | test acc | agrees with exact SVC |"
    )
    print("|---|---|---|---|---|")

    class Rows(list):  # prints each row as it is measured
        def append(self, row: tuple) -> None:  # type: ignore[override]
            super().append(row)
            name, t, acc, agree = row
            cpu = statistics.median(CPU_TIMES)
            print(f"| {name} | {t:.3f} | {cpu:.3f} | {acc:.3f} | {agree:.3f} |", flush=True)

    t_ref, ref = median_time(lambda: SVC(kernel="linear").fit(X, y), max(1, args.repeats // 2))
    ref_pred = ref.predict(X_test)
    rows = Rows()
    rows.append(("SVC(kernel=linear), exact reference", t_ref, (ref_pred == y_test).mean(), 1.0))
    candidates = [("gram", "gram: precomputed Gram + libsvm OvO (default)")]
    if not args.skip_slow:
        candidates.append(("liblinear", "liblinear LinearSVC (OvR)"))
    for solver, label in candidates:
        reps = args.repeats if solver == "gram" else 1
        t, m = median_time(lambda s=solver: LinearSVM(solver=s).fit(X, y), reps)
        pred = m.predict(X_test)
        rows.append((label, t, (pred == y_test).mean(), (pred == ref_pred).mean()))
    try:
        if args.skip_slow:
            raise ImportError
        import torch

        torch.set_num_threads(args.threads)
        t, W = median_time(lambda: torch_ovr_l2svm(X, y, 81), 1)
        pred = np.argmax(np.c_[X_test, np.ones(len(X_test))] @ W, 1)
        rows.append(
            (
                "torch L-BFGS OvR squared hinge (cold)",
                t,
                (pred == y_test).mean(),
                (pred == ref_pred).mean(),
            )
        )
        W_prev = torch_ovr_l2svm(*results[20], 81)  # warm start from a nearby problem
        t, W = median_time(lambda: torch_ovr_l2svm(X, y, 81, warm=W_prev), 1)
        pred = np.argmax(np.c_[X_test, np.ones(len(X_test))] @ W, 1)
        rows.append(
            (
                "torch L-BFGS OvR squared hinge (warm)",
                t,
                (pred == y_test).mean(),
                (pred == ref_pred).mean(),
            )
        )
    except ImportError:
        pass
    for n_pseudo in (20, 10):
        Xn, yn = results[n_pseudo]
        t, m = median_time(lambda Xn=Xn, yn=yn: LinearSVM(solver="gram").fit(Xn, yn), args.repeats)
        pred = m.predict(X_test)
        rows.append(
            (
                f"gram, N_P={n_pseudo} ({Xn.shape[0]} examples)",
                t,
                (pred == y_test).mean(),
                (pred == ref_pred).mean(),
            )
        )

    def whole_update() -> object:
        m = copy.deepcopy(model)
        m.partial_fit(X_new, y_new)
        return m

    t, m = median_time(whole_update, args.repeats)
    print(
        f"\nwhole FIASco update (clusters + pseudo-exemplars + SVM, N_P=40, "
        f"{m.n_pseudo_exemplars_} pseudo + 60 new): "
        f"median {t:.3f} s wall, {statistics.median(CPU_TIMES):.3f} s CPU; parts of the last: "
        + ", ".join(f"{k} {v:.3f} s" for k, v in m.timing_.items())
    )
    print(f"FIASco test accuracy after it: {m.score(X_test, y_test):.3f}")


def bench_growth(args: argparse.Namespace, scale: str) -> None:
    import numpy as np

    from fiasco_sim.learning import BatchSVMClassifier, FIAScoClassifier, SyntheticFeatures

    rng = np.random.default_rng(args.seed)
    if scale == "grocery":
        n_classes, D = 81, args.grocery_D
        gen = SyntheticFeatures(n_classes=n_classes, dim=1280, seed=args.seed)
        first = rng.choice(n_classes, 10, replace=False)
        plan = [np.repeat(first, 10)]
        while (
            sum(p.size for p in plan) < 3000
        ):  # ~12 classes per interval, 100 examples, classes return
            cls = rng.choice(n_classes, 12, replace=False)
            plan.append(rng.choice(cls, 100))
        learners = {
            "FIASco N_P=40": FIAScoClassifier(distance_threshold=D, n_pseudo=40, random_state=0)
        }
        batch_stop = len(plan)
        checkpoints = {1, 5, 10, 20, len(plan)}
        repeats = args.repeats
    else:
        n_classes, D = 100, args.cifar_D
        gen = SyntheticFeatures(n_classes=n_classes, dim=1280, seed=args.seed)
        order = rng.permutation(n_classes)
        plan = [np.repeat(order[i : i + 10], 450) for i in range(0, 100, 10)]
        learners = {
            "FIASco N_P=5": FIAScoClassifier(distance_threshold=D, n_pseudo=5, random_state=0),
            "FIASco N_P=40": FIAScoClassifier(distance_threshold=D, n_pseudo=40, random_state=0),
        }
        batch_stop = 3 if args.quick else len(plan)
        checkpoints = set(range(1, len(plan) + 1))
        repeats = 1
    learners["batch SVM"] = BatchSVMClassifier()
    X_test, y_test = gen.dataset(10, np.random.default_rng(args.seed + 1))
    print(
        f"\n## {scale} scale: {n_classes} classes, 1280-d, {len(plan)} updates to "
        f"{sum(p.size for p in plan)} examples, D={D}"
    )
    print(
        "| update | examples | classes seen | learner | update wall s (median) | CPU s | MB held | "
        "clusters (their MB) | test acc (seen) |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    seen_examples = 0
    skipped: list = []  # batches the batch SVM did not get in --quick mode
    from tqdm.auto import tqdm

    for step, labels in enumerate(
        tqdm(plan, desc=scale, unit="update", disable=not args.progress), start=1
    ):
        X = gen.sample(labels, rng)
        seen_examples += labels.size
        for name, learner in learners.items():
            if name == "batch SVM" and step > batch_stop:
                skipped.append((X, labels))
                if step == len(plan) and args.batch_final:
                    # its update = a refit on everything stored, so one fit on all data measures it
                    X_all = np.concatenate([learner.X_, *(b[0] for b in skipped)])
                    y_all = np.concatenate([learner.y_, *(b[1] for b in skipped)])
                    learner.fit(X_all, y_all)
                    t, cpu = learner.last_update_seconds_, learner.last_update_cpu_seconds_
                    mask = np.isin(y_test, learner.classes_)
                    print(
                        f"| {step} | {seen_examples} | {learner.classes_.size} | "
                        f"{name} (one fit on all) | {t:.3f} | "
                        f"{cpu:.3f} | {learner.nbytes / 1e6:.1f} | - | "
                        f"{learner.score(X_test[mask], y_test[mask]):.3f} |",
                        flush=True,
                    )
                continue
            reps = repeats if step in checkpoints else 1
            times, cpus = [], []
            for _ in range(reps - 1):  # the same update on copies of the state (copying not timed)
                c = copy.deepcopy(learner).partial_fit(X, labels)
                times.append(c.last_update_seconds_)
                cpus.append(c.last_update_cpu_seconds_)
            learner.partial_fit(X, labels)
            t = statistics.median([*times, learner.last_update_seconds_])
            cpu = statistics.median([*cpus, learner.last_update_cpu_seconds_])
            if step in checkpoints:
                mask = np.isin(y_test, learner.classes_)
                acc = learner.score(X_test[mask], y_test[mask])
                space = getattr(learner, "cluster_space_", None)
                clusters = (
                    f"{space.n_clusters} ({space.nbytes / 1e6:.1f} MB)"
                    if space is not None
                    else "-"
                )
                print(
                    f"| {step} | {seen_examples} | {learner.classes_.size} | {name} | {t:.3f} | "
                    f"{cpu:.3f} | {learner.nbytes / 1e6:.1f} | {clusters} | {acc:.3f} |",
                    flush=True,
                )


def bench_streaming(args: argparse.Namespace) -> None:
    import numpy as np

    from fiasco_sim.learning import (
        CECClassifier,
        FACTClassifier,
        NearestClassMeanClassifier,
        StreamingLDAClassifier,
        SyntheticFeatures,
    )

    rng = np.random.default_rng(args.seed)
    n_classes = 81
    gen = SyntheticFeatures(n_classes=n_classes, dim=1280, seed=args.seed)
    first = rng.choice(n_classes, 10, replace=False)
    plan = [np.repeat(first, 10)]
    while sum(p.size for p in plan) < 3000:
        cls = rng.choice(n_classes, 12, replace=False)
        plan.append(rng.choice(cls, 100))
    learners = {
        "NCM": NearestClassMeanClassifier(),
        "SLDA": StreamingLDAClassifier(),
        "CEC": CECClassifier(random_state=0),
        "FACT": FACTClassifier(random_state=0),
    }
    import torch  # imported here so that the first update does not time the import

    torch.set_num_threads(1)
    X_test, y_test = gen.dataset(10, np.random.default_rng(args.seed + 1))
    checkpoints = {1, 2, 5, 10, 20, len(plan)}
    print(
        f"\n## streaming learners, grocery-scale plan: {n_classes} classes, 1280-d, "
        f"{len(plan)} updates to {sum(p.size for p in plan)} examples"
    )
    print(
        "| update | examples | classes seen | learner | update wall s | CPU s | MB held | "
        "test acc (seen) | predict 810 s |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    seen_examples = 0
    worst: dict[str, float] = {}
    for step, labels in enumerate(plan, start=1):
        X = gen.sample(labels, rng)
        seen_examples += labels.size
        for name, learner in learners.items():
            learner.partial_fit(X, labels)
            if step > 1:
                worst[name] = max(worst.get(name, 0.0), learner.last_update_seconds_)
            if step in checkpoints:
                mask = np.isin(y_test, learner.classes_)
                t = time.perf_counter()
                pred = learner.predict(X_test)
                t_pred = time.perf_counter() - t
                acc = float(np.mean(pred[mask] == y_test[mask]))
                print(
                    f"| {step} | {seen_examples} | {learner.classes_.size} | {name} | "
                    f"{learner.last_update_seconds_:.3f} | "
                    f"{learner.last_update_cpu_seconds_:.3f} | {learner.nbytes / 1e6:.2f} | "
                    f"{acc:.3f} | {t_pred:.3f} |",
                    flush=True,
                )
    print("\nslowest later update (wall s): " + ", ".join(f"{k} {v:.3f}" for k, v in worst.items()))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument(
        "--part",
        nargs="+",
        choices=["solvers", "grocery", "cifar", "streaming"],
        default=["solvers", "grocery", "cifar", "streaming"],
    )
    parser.add_argument(
        "--quick",
        action="store_true",
        help="CIFAR scale: batch SVM only for the first 3 increments",
    )
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--grocery-D", type=float, default=41.0, help="D for the 81-class synthetic features"
    )
    parser.add_argument(
        "--cifar-D", type=float, default=41.0, help="D for the 100-class synthetic features"
    )
    parser.add_argument("--progress", action="store_true")
    parser.add_argument(
        "--batch-final",
        action="store_true",
        help="with --quick: still time the batch SVM's last update (one fit on all 45,000)",
    )
    parser.add_argument(
        "--skip-slow", action="store_true", help="solvers: leave out liblinear and torch (minutes)"
    )
    args = parser.parse_args()
    _set_threads(args.threads)
    print(
        f"# bench_learner: threads={args.threads}, repeats={args.repeats}, seed={args.seed}, "
        f"cores={os.cpu_count()}"
    )
    if "solvers" in args.part:
        bench_solvers(args)
    if "grocery" in args.part:
        bench_growth(args, "grocery")
    if "cifar" in args.part:
        bench_growth(args, "cifar")
    if "streaming" in args.part:
        bench_streaming(args)


if __name__ == "__main__":
    main()
