"""Table and summary.csv of the ACS-feedback study (issue 25, docs/experiments.md).

    .venv/bin/python scripts/acs_feedback_tables.py OUT [--csv CSV]

OUT is a sweep folder (``OUT/runs/*/record.json``, FIASco × strategies × seeds of one task).
Prints per strategy: seeds, average incremental and final accuracy (mean ± 95 % CI, t over the
seeds), the paired difference against ``low_class_weight`` (same seeds: same split, initial
set, stocks and layout; mean ± 95 % CI over the seeds both have), classes collected at the end
and the accuracy at 10 simulated minutes (the curve point at x = 600 s). ``--csv CSV`` writes
the same per strategy (one row) and per run (one row each) to CSV (for docs/results:
docs/results/acs_feedback_<task>/summary.csv). ``--figure PNG`` draws the paired differences
(average incremental and final accuracy, mean and 95 % CI per strategy). For ``bandit`` runs it
also prints how often each member was followed (``extra.strategy_choices``).
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

import numpy as np

from fiasco_sim.experiment.aggregate import mean_std_ci
from fiasco_sim.experiment.sweep import collect_records

BASELINE = "low_class_weight"


def at_10_min(r: dict, key: str = "accuracy") -> float:
    """The curve's ``key`` (accuracy or classes_collected) at the point nearest 600 simulated s."""
    x = np.asarray(r["curve"]["x"], dtype=float)
    i = int(np.argmin(np.abs(x - 600.0)))
    return float(r["curve"][key][i])


def fmt(values: list[float]) -> str:
    if not values:
        return "–"
    m, _, h = mean_std_ci(values)
    return (
        f"{100 * m:.1f} ± {100 * h:.1f}" if np.isfinite(h) and len(values) > 1 else f"{100 * m:.1f}"
    )


def print_bandit_choices(runs: dict[int, dict]) -> None:
    """How often the bandit followed each member, over its runs' rankings (and per run)."""
    per_run = {s: r["extra"].get("strategy_choices") for s, r in sorted(runs.items())}
    per_run = {s: c for s, c in per_run.items() if c}
    if not per_run:
        return
    members = next(iter(per_run.values()))["members"]
    total = {m: 0 for m in members}
    for c in per_run.values():
        for m in c["member"]:
            total[m] += 1
    n = sum(total.values())
    shares = ", ".join(f"{m} {100 * k / n:.0f} %" for m, k in total.items())
    print(f"\nbandit: {n} rankings over {len(per_run)} runs; followed {shares}")
    short = {m: "".join(w[0] for w in m.split("_")) for m in members}  # low_class_weight: lcw
    print("  per ranking (" + ", ".join(f"{v} = {k}" for k, v in short.items()) + "):")
    for s, c in per_run.items():
        print(f"  seed {s}: " + " ".join(short[m] for m in c["member"]))


def paired_figure(rows: list[dict], path: Path, title: str) -> None:
    """Paired differences against low class weight, one row per strategy, with 95 % CIs."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = [r for r in rows if r["acs"] != BASELINE and r["paired_seeds"] > 0]
    fig, axes = plt.subplots(1, 2, figsize=(9, 0.45 * len(rows) + 1.6), sharey=True)
    y = np.arange(len(rows))[::-1]
    for ax, key, label in (
        (axes[0], "aia", "average incremental accuracy"),
        (axes[1], "final", "final accuracy"),
    ):
        m = np.array([100 * r[f"paired_delta_{key}_vs_lcw"] for r in rows])
        h = np.array([100 * r[f"paired_delta_{key}_ci95"] for r in rows])
        ax.errorbar(m, y, xerr=np.nan_to_num(h), fmt="o", color="tab:blue", capsize=3)
        ax.axvline(0.0, color="0.3", lw=1)
        if key == "aia":
            ax.axvline(2.0, color="tab:green", lw=1, ls="--", label="the issue's goal (+2)")
            ax.legend(loc="lower right", fontsize=8)
        ax.set_xlabel(f"Δ {label} vs low class weight (points)")
        ax.grid(axis="x", alpha=0.3)
    axes[0].set_yticks(y, [f"{r['acs']} ({r['paired_seeds']})" for r in rows])
    fig.suptitle(f"{title}: paired differences, mean and 95 % CI (seeds)")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("out", type=Path)
    parser.add_argument("--csv", type=Path, default=None)
    parser.add_argument("--figure", type=Path, default=None)
    args = parser.parse_args()
    rs = collect_records(args.out)
    by: dict[str, dict[int, dict]] = {}
    for r in rs:
        by.setdefault(r["labels"]["acs"], {})[int(r["seed"])] = r
    base = by.get(BASELINE, {})
    order = [BASELINE] + sorted(k for k in by if k != BASELINE)
    print(
        "| ACS | seeds | avg. incr. acc. % (95% CI) | final acc. % (95% CI) | "
        "paired Δ AIA vs lcw, points (95% CI; seeds) "
        "| paired Δ final vs lcw | classes collected (min–max) | acc. at 10 min % "
        "| classes at 10 min |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    rows = []
    for acs in order:
        runs = by.get(acs, {})
        if not runs:
            continue
        seeds = sorted(runs)
        aia = [runs[s]["average_incremental_accuracy"] for s in seeds]
        fin = [runs[s]["final_accuracy"] for s in seeds]
        common = [s for s in seeds if s in base]
        d_aia = [
            runs[s]["average_incremental_accuracy"] - base[s]["average_incremental_accuracy"]
            for s in common
        ]
        d_fin = [runs[s]["final_accuracy"] - base[s]["final_accuracy"] for s in common]
        collected = [runs[s]["extra"].get("classes_collected", np.nan) for s in seeds]
        ten = [at_10_min(runs[s]) for s in seeds]
        ten_classes = [at_10_min(runs[s], "classes_collected") for s in seeds]
        paired = "–" if acs == BASELINE else f"{fmt(d_aia)} ({len(common)})"
        paired_f = "–" if acs == BASELINE else fmt(d_fin)
        print(
            f"| {acs} | {','.join(map(str, seeds))} | {fmt(aia)} | {fmt(fin)} | "
            f"{paired} | {paired_f} | "
            f"{int(np.min(collected))}–{int(np.max(collected))} | {fmt(ten)} | "
            f"{np.mean(ten_classes):.1f} |"
        )
        m_aia, _, h_aia = mean_std_ci(aia)
        m_fin, _, h_fin = mean_std_ci(fin)
        m_d, _, h_d = mean_std_ci(d_aia) if d_aia else (np.nan, np.nan, np.nan)
        m_df, _, h_df = mean_std_ci(d_fin) if d_fin else (np.nan, np.nan, np.nan)
        rows.append(
            {
                "acs": acs,
                "seeds": " ".join(map(str, seeds)),
                "n_seeds": len(seeds),
                "aia_mean": m_aia,
                "aia_ci95": h_aia,
                "final_mean": m_fin,
                "final_ci95": h_fin,
                "paired_delta_aia_vs_lcw": m_d,
                "paired_delta_aia_ci95": h_d,
                "paired_delta_final_vs_lcw": m_df,
                "paired_delta_final_ci95": h_df,
                "paired_seeds": len(common),
                "classes_collected_min": int(np.min(collected)),
                "classes_collected_max": int(np.max(collected)),
                "acc_at_10min_mean": float(np.mean(ten)),
                "classes_at_10min_mean": float(np.mean(ten_classes)),
            }
        )
    print_bandit_choices(by.get("bandit", {}))
    if args.figure is not None:
        paired_figure(rows, args.figure, title=rs[0]["task"])
        print(f"wrote {args.figure}")
    if args.csv is not None:
        args.csv.parent.mkdir(parents=True, exist_ok=True)
        with args.csv.open("w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)
        runs_csv = args.csv.with_name("runs.csv")
        with runs_csv.open("w", newline="") as f:
            w = csv.writer(f)
            w.writerow(
                [
                    "acs",
                    "seed",
                    "average_incremental_accuracy",
                    "final_accuracy",
                    "classes_collected",
                    "accuracy_at_10min",
                    "classes_at_10min",
                    "episode_wall_s",
                ]
            )
            for r in sorted(rs, key=lambda r: (r["labels"]["acs"], r["seed"])):
                w.writerow(
                    [
                        r["labels"]["acs"],
                        r["seed"],
                        r["average_incremental_accuracy"],
                        r["final_accuracy"],
                        r["extra"].get("classes_collected"),
                        at_10_min(r),
                        at_10_min(r, "classes_collected"),
                        round(r["timings"].get("episode_s", float("nan")), 1),
                    ]
                )
        print(f"wrote {args.csv} and {runs_csv}")


if __name__ == "__main__":
    main()
