"""Claims of docs/architecture.md that a grep can check, checked (issue 22: every claim the doc
makes is checked by a contract, a test, or removed). Each test names the sentence it holds."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "fiasco_sim"


def _sources() -> dict[str, str]:
    return {str(p.relative_to(ROOT)): p.read_text() for p in sorted(PACKAGE.rglob("*.py"))}


def _code(text: str) -> str:
    """The text without comments and docstring-ish lines (a cheap filter: lines whose first
    non-blank character is ``#``)."""
    return "\n".join(line for line in text.splitlines() if not line.lstrip().startswith("#"))


def _where(pattern: str) -> set[str]:
    rx = re.compile(pattern)
    return {path for path, text in _sources().items() if rx.search(_code(text))}


def test_threads_is_the_one_place_that_sets_torch_threads() -> None:
    """ "threads.py: the one context manager that sets and restores torch's thread count"."""
    assert _where(r"set_num_threads\(") == {"fiasco_sim/threads.py"}


def test_storage_is_the_one_csv_writer() -> None:
    """ "write_csv (the one CSV writer)"."""
    assert _where(r"csv\.(writer|DictWriter)\(") == {"fiasco_sim/storage.py"}


def test_geometry_is_the_one_angle_wrap() -> None:
    """ "wrap_angle (exact, to [-π, π)): the one angle wrap of world, sim and navigation"."""
    wraps = _where(r"%\s*\(?\s*2\s*\*\s*(np|math)\.pi|arctan2\(\s*np\.sin\(")
    assert wraps <= {"fiasco_sim/geometry.py"}, wraps
    assert "def wrap_angle" in (PACKAGE / "geometry.py").read_text()


def test_nothing_in_the_package_imports_the_task_re_export() -> None:
    """ "fiasco_sim/task.py re-exports experiment/task.py ...; nothing in the package imports
    it" (its own docstring shows the import, so it is left out)."""
    importers = _where(
        r"from fiasco_sim\.task import|import fiasco_sim\.task\b|from fiasco_sim import task\b"
    )
    assert importers - {"fiasco_sim/task.py"} == set(), importers


def test_commands_read_no_private_simulator_attributes() -> None:
    """ "sim.prefix and sim.body_position(name) replace reading private attributes (no command
    does)"."""
    readers = {p for p in _where(r"\bsim\._[a-z]") if p.startswith("fiasco_sim/commands/")}
    assert readers == set(), readers


def test_every_subcommand_module_is_listed_by_the_cli() -> None:
    """ "commands/: one module per CLI subcommand (add_parser(subparsers)); cli.py lists them"."""
    modules = {p.stem for p in (PACKAGE / "commands").glob("*.py") if not p.stem.startswith("_")}
    cli = (PACKAGE / "cli.py").read_text()
    for name in modules:
        if "def add_parser" in (PACKAGE / "commands" / f"{name}.py").read_text():
            assert re.search(rf"\b{name}\b", cli), f"cli.py does not list commands/{name}.py"
