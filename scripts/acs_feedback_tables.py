"""Table and summary.csv of the ACS-feedback study (issue 25, docs/experiments.md).

    .venv/bin/python scripts/acs_feedback_tables.py OUT [--csv CSV]

OUT is a sweep folder (``OUT/runs/*/record.json``, FIASco × strategies × seeds of one task).
Prints per strategy: seeds, average incremental and final accuracy (mean ± 95 % CI, t over the
seeds), the paired difference against ``low_class_weight`` (same seeds: same split, initial
set, stocks and layout; mean ± 95 % CI over the seeds both have), classes collected at the end
and the accuracy at 10 simulated minutes (the curve point at x = 600 s). ``--csv CSV`` writes
the same per strategy (one row) and per run (one row each) to CSV (for docs/results:
docs/results/acs_feedback_<task>/summary.csv).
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


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("out", type=Path)
    parser.add_argument("--csv", type=Path, default=None)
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
