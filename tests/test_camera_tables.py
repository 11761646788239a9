"""scripts/camera_tables.py: the classes-over-time counts and the per-seed pairs that the
study's doc tables quote, on hand-made runs whose answers are known."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "camera_tables.py"


@pytest.fixture(scope="module")
def tables():
    spec = importlib.util.spec_from_file_location("camera_tables", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    sys.modules["camera_tables"] = module
    spec.loader.exec_module(module)
    return module


def run(seed: int, classes: list[int], acs: str = "uniform") -> dict:
    """A row as ``row_of`` makes it, with evaluations every 2 simulated minutes."""
    x = [120.0 * i + (0.01 if i > 3 else 0.0) for i in range(len(classes))]
    record = {"curve": {"x": x, "classes_collected": classes}}
    return {"seed": seed, "acs": acs, "classes": float(classes[-1]), "record": record}


def test_classes_at_a_minute_take_the_nearest_evaluation(tables) -> None:
    r = run(0, [5, 10, 20, 30, 40, 50, 60, 70, 81])
    assert tables.classes_at(r, 8) == 40  # x = 480.01 s
    assert tables.classes_at(r, 16) == 81
    assert tables.classes_at(r, 7.1) == 40  # nearest, not the one before


def test_over_the_run_leaves_out_the_start(tables) -> None:
    r = run(0, [5, 10, 20])
    assert tables.classes_over_hour(r) == 15.0


def test_minute_all_is_the_first_evaluation_with_every_class(tables) -> None:
    assert tables.minute_all(run(0, [5, 30, 81, 81]), 81) == 4.0
    assert tables.minute_all(run(0, [5, 30, 80, 80]), 81) is None


def test_per_seed_orders_by_seed_and_counts_the_positive(tables) -> None:
    text = tables.per_seed([(2, 0.03), (0, -0.01), (1, 0.01)])
    assert text.endswith("(2 of 3) [-1.0, +1.0, +3.0]")
    assert text.startswith("+1.0 ± ")


def test_paired_by_seed_pairs_only_shared_seeds_in_the_first_order(tables) -> None:
    a = [{"seed": 3, "aia": 0.5}, {"seed": 1, "aia": 0.4}, {"seed": 7, "aia": 0.9}]
    b = [{"seed": 1, "aia": 0.1}, {"seed": 3, "aia": 0.2}]
    pairs = tables.paired_by_seed(a, b, "aia")
    assert [seed for seed, _ in pairs] == [3, 1]
    assert [d for _, d in pairs] == pytest.approx([0.3, 0.3])
    assert tables.paired(a, b, "aia") == pytest.approx([0.3, 0.3])


def test_classes_table_counts_short_runs_and_pairs_detected_with_oracle(tables, capsys) -> None:
    oracle = [run(0, [5, 40, 81, 81, 81]), run(1, [5, 30, 60, 64, 64])]
    detected = [run(0, [5, 20, 50, 81, 81]), run(1, [5, 25, 70, 81, 81])]
    fiasco = {("oracle", "no"): {"uniform": oracle}, ("detected", "no"): {"uniform": detected}}
    fiasco = {c: {a: g.get(a, []) for a in tables.STRATEGIES} for c, g in fiasco.items()}
    tables.classes_over_time(fiasco, [("oracle", "no"), ("detected", "no")], ["no"])
    out = capsys.readouterr().out
    assert "all = 81" in out
    # oracle: one run reaches 81 at minute 4, the other ends short at 64
    assert "| oracle | no | uniform |" in out and "4 (4–4), 1 never | 64 |" in out
    # detected: both reach 81 at minute 6; at 8 min (x = 480.01 s) both have 81
    assert "| detected | no | uniform | 81.0 ± 0.0 |" in out and "| 6 (6–6) | – |" in out
    # at 16 min both curves have ended: the nearest evaluation is the last (81 − 81, 81 − 64)
    assert "- no clutter: uniform, at 16 min: +8.5 ± " in out and "[+0.0, +17.0]" in out
