"""Task files (``tasks/*.toml``): one validated, frozen :class:`Task` per scenario.

A task file has one TOML table per section; :data:`SECTIONS` maps each section name to the
dataclass that validates it (stages add theirs with a one-line edit). Unknown sections and
unknown keys are errors that name them; absent sections take their defaults. ``--set
a.b=value`` overrides apply before validation, so they are checked the same way.

The schema lives in the experiment layer because a task is a whole experiment: it names the
config of every stage (world, sim, detector, navigation) and the experiment's own
(protocol, learner), and only the top of the stack may import them all. Each stage validates
its own section and never sees the task; :mod:`fiasco_sim.task` re-exports this module for
users and commands.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TypeVar

from fiasco_sim.config import (
    Override,
    apply_overrides,
    as_overrides,
    from_mapping,
    load_toml,
    to_dict,
)
from fiasco_sim.errors import ConfigError
from fiasco_sim.experiment.config import LearnerConfig, ProtocolConfig
from fiasco_sim.navigation.config import NavigationConfig
from fiasco_sim.perception.config import CameraConfig, DetectorConfig
from fiasco_sim.settings import TASKS_DIR
from fiasco_sim.sim.config import SimConfig
from fiasco_sim.world.config import WorldConfig

C = TypeVar("C")

SECTIONS: dict[str, type] = {
    "world": WorldConfig,
    "sim": SimConfig,
    "navigation": NavigationConfig,
    "protocol": ProtocolConfig,
    "learner": LearnerConfig,
    "detector": DetectorConfig,
    "camera": CameraConfig,
}
"""Task file sections and their config dataclasses (each with defaults for every key)."""

TOP_LEVEL_KEYS = ("name", "description")
"""Plain keys allowed at the top of a task file (besides the sections)."""


@dataclass(frozen=True)
class Task:
    """A validated task: its name, file, description and one config per section.

    Sections are reached as attributes (``task.world``, ``task.sim``) or by name
    (``task.section("navigation")``), so new sections need no change here.
    """

    name: str
    path: Path | None
    description: str = ""
    sections: dict[str, object] = field(default_factory=dict)

    def __getattr__(self, name: str) -> object:
        sections = object.__getattribute__(self, "sections")
        if name in sections:
            return sections[name]
        raise AttributeError(f"Task has no attribute or section {name!r}")

    def _typed(self, name: str, cls: type[C]) -> C:
        """Section ``name`` as its config class (``AttributeError`` when the task lacks it, as
        for any section reached as an attribute)."""
        value = self.__getattr__(name)
        if not isinstance(value, cls):
            raise ConfigError(
                f"task section [{name}] is a {type(value).__name__}, expected {cls.__name__}"
            )
        return value

    @property
    def world(self) -> WorldConfig:
        return self._typed("world", WorldConfig)

    @property
    def sim(self) -> SimConfig:
        return self._typed("sim", SimConfig)

    @property
    def navigation(self) -> NavigationConfig:
        return self._typed("navigation", NavigationConfig)

    @property
    def protocol(self) -> ProtocolConfig:
        return self._typed("protocol", ProtocolConfig)

    @property
    def learner(self) -> LearnerConfig:
        return self._typed("learner", LearnerConfig)

    @property
    def detector(self) -> DetectorConfig:
        return self._typed("detector", DetectorConfig)

    @property
    def camera(self) -> CameraConfig:
        return self._typed("camera", CameraConfig)

    def section(self, name: str) -> object:
        """The config of section ``name`` (a known section always has one)."""
        if name not in self.sections:
            raise ConfigError(
                f"unknown task section [{name}] (known: {', '.join(sorted(SECTIONS))})"
            )
        return self.sections[name]

    def replace(self, **sections: object) -> Task:
        """A copy with some section configs replaced (``task.replace(world=...)``)."""
        unknown = sorted(set(sections) - set(self.sections))
        if unknown:
            raise ConfigError(f"unknown task section [{unknown[0]}]")
        return dataclasses.replace(self, sections={**self.sections, **sections})

    def to_dict(self) -> dict[str, object]:
        """The task as plain data: name, description and every section (TOML / JSON friendly)."""
        out: dict[str, object] = {"name": self.name, "description": self.description}
        out.update({k: to_dict(v) for k, v in self.sections.items()})
        return out


def task_path(name_or_path: str | Path) -> Path:
    """``store_procedural`` -> ``tasks/store_procedural.toml``; a path (with a suffix or a
    separator) is taken as given."""
    text = str(name_or_path)
    if text.endswith(".toml") or "/" in text or "\\" in text:
        return Path(text)
    candidate = TASKS_DIR / f"{text}.toml"
    if not candidate.is_file():
        known = ", ".join(sorted(p.stem for p in TASKS_DIR.glob("*.toml"))) or "none"
        raise ConfigError(
            f"unknown task {text!r} (tasks in {TASKS_DIR}: {known}; or give a path to a .toml file)"
        )
    return candidate


def task_from_mapping(
    data: Mapping[str, object],
    name: str = "task",
    path: Path | None = None,
    check_resources: bool = True,
) -> Task:
    """Validate a task given as nested dicts (what a TOML file holds)."""
    unknown = sorted(k for k in data if k not in SECTIONS and k not in TOP_LEVEL_KEYS)
    if unknown:
        key = unknown[0]
        what = "section" if isinstance(data[key], dict) else "key"
        raise ConfigError(
            f"unknown task {what} {key!r} (sections: {', '.join(sorted(SECTIONS))}; keys: "
            f"{', '.join(TOP_LEVEL_KEYS)})"
        )
    for key in TOP_LEVEL_KEYS:
        if key in data and not isinstance(data[key], str):
            raise ConfigError(f"{key}: expected a string, got {data[key]!r}")
    sections: dict[str, object] = {}
    for sec, cls in SECTIONS.items():
        raw = data.get(sec, {})
        if not isinstance(raw, dict):
            raise ConfigError(f"{sec}: expected a table [{sec}], got {type(raw).__name__}")
        sections[sec] = from_mapping(cls, raw, prefix=sec)
    if check_resources:
        from fiasco_sim.world.arenas import check_fits
        from fiasco_sim.world.catalog import resolve_catalog

        world = sections["world"]
        assert isinstance(world, WorldConfig)  # SECTIONS["world"] built it
        catalog = resolve_catalog(world, prefix="world")  # class names, dataset folder
        check_fits(world, catalog)  # the most items per container fit, for any seed
    return Task(
        name=str(data.get("name", name)),
        path=path,
        description=str(data.get("description", "")),
        sections=sections,
    )


def check_sets_something(data: Mapping[str, object], path: Path) -> None:
    """A task file that sets no key of any section (empty, or only a name / description /
    empty tables) is almost surely a mistake (a truncated or wrong file): say so rather than
    run a full default episode. Unknown keys are left to :func:`task_from_mapping` to name."""
    if all(key in TOP_LEVEL_KEYS or (key in SECTIONS and data[key] == {}) for key in data):
        raise ConfigError(
            f"task file {path} sets nothing (no key in any of "
            f"{', '.join(f'[{s}]' for s in SECTIONS)}); set at least one, or name a task "
            f"in tasks/ (e.g. store_procedural)"
        )


def load_task(
    name_or_path: str | Path, overrides: Iterable[str | Override] = (), check_resources: bool = True
) -> Task:
    """Load and validate a task by name (``tasks/<name>.toml``) or path, with overrides
    (:class:`~fiasco_sim.config.Override`, or ``--set`` strings, parsed here).

    A file that sets nothing is an error (:func:`check_sets_something`).

    ``check_resources`` also resolves the world's classes (and, for the Grocery Store source,
    checks the dataset folder) and checks that the items fit their containers / tables, so a
    bad class list, a missing dataset or an overfull lab fails here, naming the key, rather
    than later in the scene builder.
    """
    path = task_path(name_or_path)
    data = load_toml(path)
    check_sets_something(data, path)
    parsed = as_overrides(overrides)
    if parsed:
        data = apply_overrides(data, parsed)
    return task_from_mapping(data, name=path.stem, path=path, check_resources=check_resources)
