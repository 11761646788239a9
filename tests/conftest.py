"""Shared fixtures: thread limits, dataset skip markers, temp caches."""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("LP_NUM_THREADS", "1")
os.environ.setdefault("FIASCO_THREADS", "1")

from pathlib import Path  # noqa: E402

import pytest  # noqa: E402

import fiasco_sim.gl  # noqa: E402,F401  (chooses MUJOCO_GL before any test imports mujoco)
from fiasco_sim.settings import GROCERY_ENV, grocery_root  # noqa: E402


@pytest.fixture(scope="session")
def grocery_path() -> Path:
    """The Grocery Store dataset root; skips the test with a reason when it is absent."""
    root = grocery_root(required=False)
    if root is None:
        pytest.skip(
            f"Grocery Store dataset not available: set {GROCERY_ENV} (the folder holding dataset/)"
        )
    return root


@pytest.fixture(autouse=True)
def _isolated_cache(
    tmp_path_factory: pytest.TempPathFactory, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Feature caches of tests go to a per-session temp dir, never the user's cache."""
    monkeypatch.setenv("FIASCO_CACHE_DIR", str(tmp_path_factory.getbasetemp() / "cache"))
