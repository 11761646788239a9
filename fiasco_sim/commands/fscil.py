"""``fiasco-sim fscil``: the offline few-shot class-incremental benchmark (no simulation)."""

from __future__ import annotations

import argparse


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "fscil",
        help="offline N-way k-shot class-incremental benchmark (FIASco, batch SVM, NCM, SLDA, CEC, "
        "FACT)",
        description=(
            "The paper's pure FSCIL setting: per seed the classes are shuffled and shown in "
            "sessions of WAYS classes with SHOTS training images each; after every increment each "
            "learner is scored on the test images of the classes seen so far. Writes "
            "DIR/fscil.csv, DIR/summary.csv (mean and std of the average incremental accuracy "
            "over seeds) and DIR/fscil.png."
        ),
    )
    p.add_argument(
        "--dataset", default="procedural", help="procedural (default, embedded) or grocery"
    )
    p.add_argument(
        "--backbone", default=None, help="feature extractor (default: the best on Grocery val)"
    )
    p.add_argument("--ways", type=int, default=10, help="classes per session (default 10)")
    p.add_argument(
        "--shots", type=int, default=5, help="training images per class and session (default 5)"
    )
    p.add_argument("--seeds", type=int, default=10, help="number of seeds 0..SEEDS-1 (default 10)")
    p.add_argument("--first-seed", type=int, default=0, help="first seed (default 0)")
    p.add_argument(
        "--out", default="runs/fscil", metavar="DIR", help="output directory (default runs/fscil)"
    )
    p.add_argument(
        "--grocery-root", default=None, help="Grocery Store root (default $FIASCO_GROCERY_ROOT)"
    )
    p.add_argument(
        "--n-classes", type=int, default=40, help="procedural: number of classes (default 40)"
    )
    p.add_argument(
        "--n-per-class",
        type=int,
        default=15,
        help="procedural: training images per class the shots are drawn from (default 15)",
    )
    p.add_argument(
        "--n-test-per-class",
        type=int,
        default=10,
        help="procedural: test images per class (default 10)",
    )
    p.add_argument(
        "--distance-threshold",
        "-D",
        type=float,
        default=None,
        help="FIASco's D (default: the calibrated value of the backbone, docs/perception.md)",
    )
    p.add_argument(
        "--n-pseudo",
        type=int,
        default=40,
        help="FIASco's N_P, pseudo-exemplars per class (default 40)",
    )
    p.add_argument(
        "--learners",
        default="fiasco,batch_svm,ncm",
        help="comma-separated subset of fiasco,batch_svm (alias svm),ncm,slda,cec,fact "
        "(default fiasco,batch_svm,ncm)",
    )
    p.add_argument(
        "--base-classes",
        type=int,
        default=0,
        help="traditional FSCIL: a first session of this many classes with all their training "
        "images, then WAYS-way SHOTS-shot sessions (default 0: pure FSCIL)",
    )
    p.add_argument(
        "--shrinkage", type=float, default=1e-4, help="SLDA covariance shrinkage (default 1e-4)"
    )
    p.add_argument(
        "--hidden-dim", type=int, default=256, help="CEC/FACT head hidden width (default 256)"
    )
    p.add_argument(
        "--epochs", type=int, default=50, help="CEC/FACT first-session epochs (default 50)"
    )
    p.add_argument(
        "--lr", type=float, default=0.1, help="CEC/FACT first-session learning rate (default 0.1)"
    )
    p.add_argument(
        "--episodes", type=int, default=100, help="CEC pseudo-incremental episodes (default 100)"
    )
    p.add_argument("--n-virtual", type=int, default=40, help="FACT virtual classes (default 40)")
    p.add_argument(
        "--threads",
        type=int,
        default=None,
        help="torch threads (default $FIASCO_THREADS or all cores)",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from fiasco_sim.experiment.fscil import ALIASES, FSCILSettings, run_benchmark
    from fiasco_sim.storage import check_output_dir

    settings = FSCILSettings(
        dataset=args.dataset,
        backbone=args.backbone,
        ways=args.ways,
        shots=args.shots,
        seeds=args.seeds,
        first_seed=args.first_seed,
        n_classes=args.n_classes,
        n_per_class=args.n_per_class,
        n_test_per_class=args.n_test_per_class,
        grocery_root=args.grocery_root,
        distance_threshold=args.distance_threshold,
        n_pseudo=args.n_pseudo,
        threads=args.threads,
        learners=tuple(
            ALIASES.get(n.strip(), n.strip()) for n in args.learners.split(",") if n.strip()
        ),
        base_classes=args.base_classes,
        shrinkage=args.shrinkage,
        hidden_dim=args.hidden_dim,
        epochs=args.epochs,
        lr=args.lr,
        episodes=args.episodes,
        n_virtual=args.n_virtual,
    )
    settings.validate()
    out = check_output_dir(args.out, "--out")
    # run_benchmark checks the weights and builds every feature bank before DIR is created
    _, summary, paths = run_benchmark(settings, out, progress=not args.no_progress)
    print(
        f"{'learner':<10} {'avg incremental acc (± std; ± 95% CI)':>38}  seeds  last   update wall "
        "s / CPU s (first | later)"
    )
    for r in summary:
        print(
            f"{r['learner']:<10} {100 * r['mean']:>12.1f} ± {100 * r['std']:4.1f} %  ± "
            f"{100 * r['ci95']:4.1f} %          {r['n_seeds']:>3}  {100 * r['last']:5.1f}  "
            f"{r['first_update_s']:.3f} / {r['first_update_cpu_s']:.3f} | "
            f"{r['later_update_s']:.3f} / {r['later_update_cpu_s']:.3f}"
        )
    print(f"wrote {paths['curves']}, {paths['summary']}, {paths['plot']} and {paths['run']}")
    return 0
