"""The layer rules as a checked contract: ``lint-imports`` (import-linter; contracts under
``[tool.importlinter]`` in pyproject.toml) must pass, and must fail on each kind of broken rule.

Runs with the suite so CI fails on an upward import, a MuJoCo import in learning or navigation,
or an import circle between the modules of a package; import-linter comes with the dev extra."""

from __future__ import annotations

import importlib.util
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _lint_imports(root: Path) -> subprocess.CompletedProcess[str]:
    if importlib.util.find_spec("importlinter") is None:
        pytest.fail(
            "import-linter is not installed: pip install -e '.[dev]' "
            "(the layer check is part of the suite)"
        )
    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join([str(root), os.environ.get("PYTHONPATH", "")]),
    }
    code = (
        "import sys; from importlinter.cli import lint_imports_command; "
        "sys.exit(lint_imports_command())"
    )
    return subprocess.run(
        [sys.executable, "-c", code, "--no-cache"],
        cwd=root,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )


def test_lint_imports_keeps_every_contract() -> None:
    proc = _lint_imports(ROOT)
    assert proc.returncode == 0, (
        f"lint-imports found a broken layer rule:\n{proc.stdout[-6000:]}{proc.stderr[-2000:]}"
    )
    assert "0 broken" in proc.stdout


def test_lint_imports_fails_on_an_upward_import_mujoco_in_navigation_and_a_circle(
    tmp_path: Path,
) -> None:
    """A copy of the package with three broken rules: learning imports the experiment layer,
    navigation imports MuJoCo, and the mode registry imports a mode (an import circle)."""
    shutil.copytree(
        ROOT / "fiasco_sim",
        tmp_path / "fiasco_sim",
        ignore=shutil.ignore_patterns("__pycache__", "data"),
    )
    shutil.copy(ROOT / "pyproject.toml", tmp_path / "pyproject.toml")
    for path, line in (
        ("learning/base.py", "import fiasco_sim.experiment.runner"),
        ("navigation/astar.py", "import mujoco"),
        ("navigation/registry.py", "import fiasco_sim.navigation.modes.field"),
    ):
        target = tmp_path / "fiasco_sim" / path
        target.write_text(target.read_text() + f"\n{line}  # noqa\n")
    proc = _lint_imports(tmp_path)
    assert proc.returncode != 0
    out = proc.stdout
    assert "3 broken" in out, out[-4000:]
    assert "fiasco_sim.learning is not allowed to import fiasco_sim.experiment" in out
    assert "fiasco_sim.navigation.astar -> mujoco" in out
    assert "No cycles are allowed in fiasco_sim.navigation" in out


def _fresh(code: str) -> str:
    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]),
    }
    proc = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, env=env, capture_output=True, text=True, timeout=300
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    return proc.stdout.strip()


def test_the_mode_registry_is_filled_by_importing_it_alone() -> None:
    """No circle, yet no missing mode: the navigation package's __init__ registers the modes."""
    out = _fresh("from fiasco_sim.navigation.registry import MODES; print(' '.join(sorted(MODES)))")
    assert out == "astar hybrid ompl potential_field"


def test_the_oracle_detector_is_built_without_torch() -> None:
    """The detector registry imports a detector's module only when it is built."""
    out = _fresh(
        "import sys; from fiasco_sim.perception.detectors import DETECTORS, make_detector; "
        "d = make_detector('oracle'); print(d.name, sorted(DETECTORS), 'torch' in sys.modules)"
    )
    assert out == "oracle ['grid', 'onnx', 'oracle'] False"
