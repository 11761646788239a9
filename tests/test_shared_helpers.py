"""The one wrap_angle, CSV writer and torch-threads helper the whole package uses."""

from __future__ import annotations

import math

import pytest

from fiasco_sim.geometry import wrap_angle
from fiasco_sim.storage import write_csv
from fiasco_sim.threads import torch_threads


@pytest.mark.parametrize(
    "angle, expected",
    [
        (0.0, 0.0),
        (math.pi, -math.pi),
        (-math.pi, -math.pi),
        (3 * math.pi, -math.pi),
        (2 * math.pi + 0.5, 0.5),
        (-2 * math.pi - 0.5, -0.5),
        (7.0, 7.0 - 2 * math.pi),
    ],
)
def test_wrap_angle_range(angle: float, expected: float) -> None:
    assert wrap_angle(angle) == pytest.approx(expected, abs=1e-12)
    assert -math.pi <= wrap_angle(angle) < math.pi


def test_wrap_angle_is_exact_in_range() -> None:
    # (a + pi) % 2pi - pi rounds: 0.1 came back as 0.10000000000000009. In range, nothing may move.
    for a in (0.1, -0.1, 1e-17, 3.0, -3.1415, 2.5e-9):
        assert wrap_angle(a) == a


def test_write_csv_formats_floats_and_fills_missing(tmp_path) -> None:
    path = write_csv(
        tmp_path / "t.csv",
        [{"a": 0.5, "b": "x", "extra": 1}, {"a": float("nan"), "c": 3}],
        ("a", "b", "c"),
    )
    assert path.read_text(encoding="utf-8").splitlines() == ["a,b,c", "0.500000,x,", "nan,,3"]


def test_torch_threads_sets_and_restores() -> None:
    torch = pytest.importorskip("torch")
    before = torch.get_num_threads()
    target = 1 if before != 1 else 2
    with torch_threads(target):
        assert torch.get_num_threads() == target
    assert torch.get_num_threads() == before
    with pytest.raises(RuntimeError), torch_threads(target):
        raise RuntimeError("boom")
    assert torch.get_num_threads() == before
    with torch_threads(None):
        assert torch.get_num_threads() == before
