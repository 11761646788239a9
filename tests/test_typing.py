"""The type checker on the package: ``python -m mypy`` (settings in pyproject.toml) must pass.

Runs with the suite so CI fails on a type error; mypy comes with the dev extra."""

from __future__ import annotations

import importlib.util
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.slow
def test_mypy_is_clean_on_the_package() -> None:
    if importlib.util.find_spec("mypy") is None:
        pytest.fail(
            "mypy is not installed: pip install -e '.[dev]' (the type check is part of the suite)"
        )
    proc = subprocess.run(
        [sys.executable, "-m", "mypy"], cwd=ROOT, capture_output=True, text=True, timeout=900
    )
    assert proc.returncode == 0, f"mypy found errors:\n{proc.stdout[-6000:]}{proc.stderr[-2000:]}"
    assert "Success" in proc.stdout
