"""The project stands alone: its docs, README and scripts point at nothing outside the checkout."""

from __future__ import annotations

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _project_texts() -> list[Path]:
    files = [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]
    for folder, pattern in (
        ("scripts", "*.py"),
        ("scripts", "*.sh"),
        ("fiasco_sim", "*.py"),
        ("tasks", "*.toml"),
    ):
        files += sorted((ROOT / folder).rglob(pattern))
    files.append(ROOT / "tests" / "conftest.py")
    return [f for f in files if f.is_file()]


def test_docs_exist() -> None:
    texts = _project_texts()
    assert ROOT / "docs" / "design.md" in texts and ROOT / "docs" / "architecture.md" in texts
    assert "docs/design.md" in (ROOT / "README.md").read_text(encoding="utf-8")


@pytest.mark.parametrize("needle", ["../shared", "shared/docs", "shared/datasets"])
def test_nothing_points_outside_the_project(needle: str) -> None:
    offenders = [
        str(f.relative_to(ROOT))
        for f in _project_texts()
        if needle in f.read_text(encoding="utf-8")
    ]
    assert offenders == [], f"{needle!r} in {offenders}"


def test_docs_do_not_cite_the_unshipped_design_file() -> None:
    docs = [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]
    assert [
        str(f.relative_to(ROOT)) for f in docs if "DESIGN.md" in f.read_text(encoding="utf-8")
    ] == []
