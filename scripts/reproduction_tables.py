"""Tables and figures of docs/reproduction.md from the records of scripts/reproduction_runs.sh.

    .venv/bin/python scripts/reproduction_tables.py OUT [--figures docs/figures]
                                                    [--name NAME --title TITLE]

Prints the paper-preset table (average incremental and final accuracy, mean ± 95 % CI over
seeds, learner × strategy; every ``grid*`` folder under OUT), the paired comparisons of the
grid (each FIASco strategy − FIASco uniform, each learner − FIASco under the same strategy;
same seed = same split, initial set, stocks and layout) and the ablation table: for each switch
and strategy the paired difference of average incremental accuracy, switched − paper preset,
mean ± 95 % CI (t over the seeds both have; a switch may run fewer seeds than the grid), and
the paper's answers under each switch: low class weight − uniform and high cluster variance −
uniform, both runs switched, paired by seed.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from fiasco_sim.experiment.aggregate import mean_std_ci
from fiasco_sim.experiment.record import read_record


def records(directory: Path) -> list[dict]:
    out = []
    for path in sorted(directory.glob("runs/*/record.json")):
        r = read_record(path)
        if r is not None:
            out.append(r)
    return out


def pct(values: list[float]) -> str:
    m, _, h = mean_std_ci(values)
    return f"{100 * m:.1f} ± {100 * h:.1f}" if np.isfinite(h) else f"{100 * m:.1f}"


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("out", type=Path)
    parser.add_argument("--figures", type=Path, default=None)
    parser.add_argument(
        "--name", default="reproduction", help="figure file prefix (NAME_accuracy.png, ...)"
    )
    parser.add_argument("--title", default="paper preset, store_grocery_paper", help="figure title")
    args = parser.parse_args()
    grid = [r for d in sorted(args.out.glob("grid*")) for r in records(d)]
    print(
        "| learner | ACS | seeds | avg. incr. acc. % (95% CI) | final acc. % (95% CI) | "
        "train s/update | "
        "mean cluster weight | singleton share | classes collected (min–max) |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    keys = sorted({(r["labels"]["learner"], r["labels"]["acs"]) for r in grid})
    for learner, acs in keys:
        rs = sorted(
            [r for r in grid if (r["labels"]["learner"], r["labels"]["acs"]) == (learner, acs)],
            key=lambda r: r["seed"],
        )
        print(
            f"| {learner} | {acs} | {len(rs)} | "
            f"{pct([r['average_incremental_accuracy'] for r in rs])} | "
            f"{pct([r['final_accuracy'] for r in rs])} | "
            f"{np.mean([r['timings']['train_time_per_update_s'] for r in rs]):.3f} | "
            f"{np.mean([r['extra'].get('mean_cluster_weight', np.nan) for r in rs]):.2f} | "
            f"{np.mean([r['extra'].get('singleton_fraction', np.nan) for r in rs]):.2f} | "
            f"{collected_range(rs)} |"
        )
    print()
    by_key = {
        key: {r["seed"]: r for r in grid if (r["labels"]["learner"], r["labels"]["acs"]) == key}
        for key in keys
    }
    print(
        "| comparison (paired by seed) | seeds | Δ avg. incr. acc. (points, 95% CI) | "
        "Δ final acc. (points, 95% CI) |"
    )
    print("|---|---|---|---|")
    for (learner, acs), rs in sorted(by_key.items()):
        if learner == "fiasco" and acs != "uniform":
            paired_row(
                [f"fiasco {acs} − fiasco uniform"], rs, by_key.get(("fiasco", "uniform"), {})
            )
    for (learner, acs), rs in sorted(by_key.items()):
        if learner != "fiasco" and ("fiasco", acs) in by_key:
            paired_row([f"{learner} − fiasco ({acs})"], rs, by_key[("fiasco", acs)])
    print()
    print(
        "| switched back to | ACS | seeds | Δ avg. incr. acc. (points, 95% CI) | "
        "Δ final acc. (points, 95% CI) |"
    )
    print("|---|---|---|---|---|")
    ablation = args.out / "ablation"
    switched: dict[tuple[str, str], dict[int, dict]] = {}  # (switch, acs) → seed → record
    for acs_dir in sorted(ablation.glob("*")) if ablation.exists() else []:
        acs = acs_dir.name
        for sw in sorted(acs_dir.glob("*")):
            switched[(sw.name, acs)] = {r["seed"]: r for r in records(sw)}
            paired_row([sw.name, acs], switched[(sw.name, acs)], by_key.get(("fiasco", acs), {}))
    print()
    # the paper's answers under each switch: each strategy − uniform, both runs switched
    print(
        "| under | comparison (paired by seed) | seeds | Δ avg. incr. acc. (points, 95% CI) | "
        "Δ final acc. (points, 95% CI) |"
    )
    print("|---|---|---|---|---|")
    uniform = by_key.get(("fiasco", "uniform"), {})
    ablation_seeds = set().union(*switched.values()) if switched else set(uniform)
    for acs in ("low_class_weight", "high_cluster_variance"):  # the preset on the ablation's seeds
        preset = {s: r for s, r in by_key.get(("fiasco", acs), {}).items() if s in ablation_seeds}
        paired_row(["paper preset", f"{acs} − uniform"], preset, uniform)
    for name in sorted({k[0] for k in switched}):
        # uniform reads no statistic: under the unseen rule its preset runs are its switched runs
        base = switched.get((name, "uniform"), uniform if name == "unseen" else {})
        for acs in ("low_class_weight", "high_cluster_variance"):
            if (name, acs) in switched:
                paired_row([name, f"{acs} − uniform"], switched[(name, acs)], base)
    if args.figures is not None:
        from fiasco_sim.experiment.plots import accuracy_figure, collected_figure, cost_figure

        args.figures.mkdir(parents=True, exist_ok=True)
        paper_grid = [
            r for r in grid if r["labels"]["learner"] in ("fiasco", "svm")
        ]  # the paper's grid
        accuracy_figure(paper_grid, args.figures / f"{args.name}_accuracy.png", title=args.title)
        cost_figure(paper_grid, args.figures / f"{args.name}_cost.png")
        collected_figure(paper_grid, args.figures / f"{args.name}_collected.png", title=args.title)


def collected_range(rs: list[dict]) -> str:
    n = [r["extra"]["classes_collected"] for r in rs if "classes_collected" in r.get("extra", {})]
    return f"{min(n)}–{max(n)}" if n else "–"


def paired_row(cells: list[str], rs: dict[int, dict], base: dict[int, dict]) -> None:
    """One table row: ``cells``, then the seeds and the paired (same seed) Δs of rs − base."""
    seeds = sorted(set(rs) & set(base))
    if len(seeds) < 2:
        return
    d_avg = [
        rs[s]["average_incremental_accuracy"] - base[s]["average_incremental_accuracy"]
        for s in seeds
    ]
    d_fin = [rs[s]["final_accuracy"] - base[s]["final_accuracy"] for s in seeds]
    print(f"| {' | '.join(cells)} | {len(seeds)} | {fmt_delta(d_avg)} | {fmt_delta(d_fin)} |")


def fmt_delta(values: list[float]) -> str:
    m, _, h = mean_std_ci(values)
    return f"{100 * m:+.1f} ± {100 * h:.1f}"


if __name__ == "__main__":
    main()
