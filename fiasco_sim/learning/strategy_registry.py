"""The ACS strategy registry: every strategy by name, with its settings, its needs and its
flags, so that ``fiasco-sim run --acs NAME`` and a sweep's ``--acs all`` find a strategy
wherever it is defined.

A strategy is a class with ``rank(learner, classes, context=None)`` (the
:class:`fiasco_sim.contracts.Strategy` protocol; :class:`fiasco_sim.learning.acs.BaseStrategy`
gives the seeded tie-breaking) registered with :func:`register_strategy`::

    @register_strategy("my_strategy", options={"alpha": (1.0, [Interval(float, 0, None)])},
                       needs=[("cluster_space",)])
    class MyStrategy(BaseStrategy):
        def __init__(self, random_state=0, alpha=1.0): ...
        def rank(self, learner, classes, context=None): ...

Where a strategy may live: the paper's strategies in :mod:`fiasco_sim.learning.acs`, the
others in the package :mod:`fiasco_sim.learning.strategies` — every module put there is
imported when the registry is first read, so a new strategy is one new file — or any installed
package that names its module under the entry-point group ``fiasco_sim.strategies``.

``options`` are the strategy's settings (``learner.acs_options`` in a task), each a default and
a constraint list of :mod:`fiasco_sim.constraints`; a bad value is a one-line ConfigError
naming ``learner.acs_options.KEY``. ``needs`` lists the learner capabilities
(:data:`fiasco_sim.contracts.CAPABILITIES`) as groups of alternatives: every group needs one of
its capabilities. ``in_all``: whether ``--acs all`` includes it (a strategy that reads the test
set never is).
"""

from __future__ import annotations

import importlib
import pkgutil
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from types import SimpleNamespace
from typing import TYPE_CHECKING, TypeVar

from fiasco_sim.constraints import Constraint, check_values
from fiasco_sim.errors import ConfigError, FiascoError

if TYPE_CHECKING:
    from fiasco_sim.contracts import Strategy

T = TypeVar("T")

#: one setting of a strategy: (default, constraints; ``None`` among them allows ``None``)
Option = tuple[object, list[Constraint | None]]
#: a validated option table: option name -> (default, constraints)
OptionTable = Mapping[str, Option]
#: a strategy's settings by name, as validated
Settings = dict[str, object]
#: settings -> (needs, uses_feedback) of a strategy that depends on others
Resolver = Callable[[Settings], tuple[tuple[tuple[str, ...], ...], bool]]


@dataclass(frozen=True)
class StrategySpec:
    """A registered strategy: its class (built as ``cls(random_state, **options)``), settings,
    needs and flags (module docstring)."""

    name: str
    cls: type
    options: dict[str, Option] = field(default_factory=dict)
    needs: tuple[tuple[str, ...], ...] = ()
    uses_feedback: bool = False
    reads_test_set: bool = False
    in_all: bool = True
    check_options: Callable[[Settings, str], None] | None = None
    #: options -> needs / feedback of a strategy that depends on others (combined, bandit)
    resolve: Resolver | None = None

    def settings(
        self, options: Mapping[str, object] | None = None, prefix: str = "learner.acs_options"
    ) -> Settings:
        """The strategy's settings: defaults updated by ``options``, validated (ConfigError naming
        the key)."""
        given = dict(options or {})
        unknown = sorted(set(given) - set(self.options))
        if unknown:
            known = ", ".join(sorted(self.options)) or "none"
            raise ConfigError(
                f"{prefix}.{unknown[0]}: strategy {self.name} has no such setting (settings: "
                f"{known})"
            )
        values = {k: given.get(k, default) for k, (default, _) in self.options.items()}
        check_values(
            SimpleNamespace(**values), {k: c for k, (_, c) in self.options.items()}, prefix
        )
        if self.check_options is not None:
            self.check_options(values, prefix)
        return values

    def requirements(
        self, options: Mapping[str, object] | None = None
    ) -> tuple[tuple[tuple[str, ...], ...], bool]:
        """(needs, uses_feedback) with ``options`` (a combination's depend on its members)."""
        if self.resolve is None:
            return self.needs, self.uses_feedback
        return self.resolve(self.settings(options))


_REGISTRY: dict[str, StrategySpec] = {}
_LOADED = False


def register_strategy(
    name: str,
    *,
    options: OptionTable | None = None,
    needs: Sequence[Sequence[str]] = (),
    uses_feedback: bool = False,
    reads_test_set: bool = False,
    in_all: bool | None = None,
    check_options: Callable[[Settings, str], None] | None = None,
    resolve: Resolver | None = None,
) -> Callable[[type[T]], type[T]]:
    """Class decorator: register the strategy class under ``name`` (module docstring)."""
    from fiasco_sim.contracts import CAPABILITIES

    groups = tuple(tuple(g) for g in needs)
    bad = [c for g in groups for c in g if c not in CAPABILITIES]
    if bad or any(not g for g in groups):
        raise FiascoError(
            f"strategy {name}: unknown learner capability {bad[0] if bad else '(empty group)'}; "
            f"choose from {', '.join(CAPABILITIES)}"
        )
    if not name or not name.replace("_", "").isalnum():
        raise FiascoError(f"strategy name {name!r} must be a non-empty word (letters, digits, _)")

    def decorate(cls: type[T]) -> type[T]:
        if name in _REGISTRY and _REGISTRY[name].cls is not cls:
            raise FiascoError(
                f"strategy {name!r} is registered twice ({_REGISTRY[name].cls.__name__}, "
                f"{cls.__name__})"
            )
        _REGISTRY[name] = StrategySpec(
            name,
            cls,
            dict(options or {}),
            groups,
            uses_feedback,
            reads_test_set,
            (not reads_test_set) if in_all is None else (in_all and not reads_test_set),
            check_options,
            resolve,
        )
        return cls

    return decorate


def _load() -> None:
    """Import every module that registers strategies (once): the paper's, the package's,
    plugins'."""
    global _LOADED
    if _LOADED:
        return
    _LOADED = True
    importlib.import_module("fiasco_sim.learning.acs")
    package = importlib.import_module("fiasco_sim.learning.strategies")
    for info in sorted(pkgutil.iter_modules(package.__path__), key=lambda m: m.name):
        importlib.import_module(f"{package.__name__}.{info.name}")
    from importlib.metadata import entry_points

    for entry in sorted(entry_points(group="fiasco_sim.strategies"), key=lambda e: e.name):
        entry.load()


def strategy_spec(name: str) -> StrategySpec:
    """The registered strategy ``name`` (FiascoError listing the names if there is none)."""
    _load()
    if name not in _REGISTRY:
        raise FiascoError(
            f"unknown ACS strategy {name!r}; choose one of {', '.join(strategy_names(every=True))}"
        )
    return _REGISTRY[name]


def strategy_names(every: bool = False) -> tuple[str, ...]:
    """Registered strategy names in registration order: those of ``--acs all`` (``every``: all of
    them, the test-set ceiling included)."""
    _load()
    return tuple(n for n, s in _REGISTRY.items() if every or s.in_all)


def make_strategy(name: str, random_state: int | None = 0, **options: object) -> Strategy:
    """The strategy ``name`` with its settings ``options`` (validated), seeded by
    ``random_state``."""
    spec = strategy_spec(name)
    settings = spec.settings(options, prefix="acs_options")
    return spec.cls(random_state, **settings)
