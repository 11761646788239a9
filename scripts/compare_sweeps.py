#!/usr/bin/env python
"""Paired before/after comparison of two sweeps' records (issue 23, decision 4: equivalence).

Pairs the runs of two sweep folders by (strategy, seed) and prints, per strategy, the mean ± std
of each side and the paired difference (after − before) with its 95 % t confidence interval:
average incremental accuracy and final accuracy (points), classes collected, escapes.

    .venv/bin/python scripts/compare_sweeps.py BEFORE_DIR AFTER_DIR
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from scipy import stats

METRICS: tuple[tuple[str, Callable[[dict[str, Any]], float]], ...] = (
    ("average incremental accuracy (points)", lambda r: 100.0 * r["average_incremental_accuracy"]),
    ("final accuracy (points)", lambda r: 100.0 * r["final_accuracy"]),
    ("classes collected", lambda r: float(r["curve"]["classes_collected"][-1])),
    ("escapes", lambda r: float(r["escapes"])),
)


def sd(x: np.ndarray) -> float:
    """Sample standard deviation (0 for one value)."""
    return float(x.std(ddof=1)) if x.size > 1 else 0.0


def load(folder: Path) -> dict[tuple[str, int], dict[str, Any]]:
    """Every record under ``folder`` keyed by (ACS strategy, seed)."""
    out = {}
    for path in sorted(folder.rglob("record.json")):
        record = json.loads(path.read_text())
        out[(record["labels"]["acs"], int(record["seed"]))] = record
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("before", type=Path)
    p.add_argument("after", type=Path)
    args = p.parse_args(argv)
    before, after = load(args.before), load(args.after)
    for acs in sorted({k[0] for k in before} | {k[0] for k in after}):
        seeds = sorted(s for (a, s) in before if a == acs and (a, s) in after)
        print(f"{acs}: {len(seeds)} paired seeds {seeds}")
        for name, metric in METRICS:
            b = np.array([metric(before[(acs, s)]) for s in seeds])
            a = np.array([metric(after[(acs, s)]) for s in seeds])
            if not seeds:
                continue
            d = a - b
            line = (
                f"  {name}: before {b.mean():.2f} ± {sd(b):.2f}, "
                f"after {a.mean():.2f} ± {sd(a):.2f}, Δ {d.mean():+.3f}"
            )
            if d.size > 1:
                h = float(stats.t.ppf(0.975, d.size - 1)) * sd(d) / np.sqrt(d.size)
                line += f", paired 95% CI [{d.mean() - h:+.3f}, {d.mean() + h:+.3f}]"
            print(line)
            if name.startswith("average"):
                print(
                    "    per seed Δ: "
                    + " ".join(f"s{s} {x:+.2f}" for s, x in zip(seeds, d, strict=True))
                )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
