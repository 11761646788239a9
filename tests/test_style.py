"""The code's style is checked, not hoped for: ruff's lint rules (E501 included) and its
formatter over the package, the tests and the scripts (issue 22)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TREES = ["fiasco_sim", "tests", "scripts"]


def _ruff(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "ruff", *args, *TREES],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=False,
    )


def test_ruff_lint_passes() -> None:
    result = _ruff("check", "--no-cache")
    assert result.returncode == 0, result.stdout[-4000:] + result.stderr[-2000:]


def test_ruff_format_is_applied() -> None:
    result = _ruff("format", "--check", "--no-cache")
    assert result.returncode == 0, (
        "run `ruff format fiasco_sim tests scripts`:\n" + result.stdout[-4000:]
    )


def _package_lines() -> list[tuple[str, int, str]]:
    lines = []
    for path in sorted((ROOT / "fiasco_sim").rglob("*.py")):
        for i, line in enumerate(path.read_text().splitlines(), start=1):
            lines.append((str(path.relative_to(ROOT)), i, line))
    return lines


def test_any_is_rare() -> None:
    """Types say what a value is: ``Any`` in at most 120 lines of the package (issue 22)."""
    import re

    hits = [f"{p}:{i}" for p, i, line in _package_lines() if re.search(r"\bAny\b", line)]
    assert len(hits) <= 120, f"{len(hits)} lines name Any (at most 120):\n" + "\n".join(hits)


def test_every_getattr_says_why() -> None:
    """Attributes are declared, not probed: at most 15 ``getattr(`` in the package, each with a
    comment on its line or the line above saying why it must stay (issue 22)."""
    lines = _package_lines()
    hits = [k for k, (_, _, line) in enumerate(lines) if "getattr(" in line]
    assert len(hits) <= 15, f"{len(hits)} getattr( calls (at most 15)"
    silent = [
        f"{lines[k][0]}:{lines[k][1]}"
        for k in hits
        if "#" not in lines[k][2] and not lines[k - 1][2].strip().startswith("#")
    ]
    assert not silent, "getattr( without a comment saying why:\n" + "\n".join(silent)
