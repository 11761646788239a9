"""Declared parameter constraints of the config sections (scikit-learn's ``_parameter_constraints``
as the model).

A config dataclass declares one table, ``_parameter_constraints: ClassVar[dict[str, list]]``,
mapping a field name to the constraints its value may satisfy (any one of them, as in
scikit-learn; ``None`` in the list allows ``None``). :func:`check_constraints` checks a config
against its table in one place and raises a one-line :class:`~fiasco_sim.errors.ConfigError`
naming the dotted key (``protocol.interval_s: must be > 0, got 0.0``). What a table cannot say —
rules between fields (``navigation.d_close`` below ``d_far``) — stays in the section's
``validate``, which calls :func:`check_constraints` first.

Types are checked before (``fiasco_sim.config.from_mapping``); a constraint still rejects a
value of the wrong kind (a bool for an integer, NaN or inf for a number), since configs may be
built in code.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from collections.abc import Callable, Sequence
from dataclasses import dataclass, fields
from typing import ClassVar, Literal, Protocol, TypeGuard, runtime_checkable

import numpy as np

from fiasco_sim.errors import ConfigError

__all__ = [
    "Constraint",
    "Finite",
    "Interval",
    "Options",
    "Pair",
    "ConstraintTable",
    "check_constraints",
    "check_values",
]


class Constraint(Protocol):
    """What a table entry is: a test of a value and the words of the error when it fails."""

    def holds(self, value: object) -> bool: ...

    def describe(self, value: object) -> str: ...


#: a ``_parameter_constraints`` table: field name -> the constraints one of which its value must
#: satisfy (``None`` in the list allows ``None``)
ConstraintTable = dict[str, list[Constraint | None]]


def _is_int(value: object) -> TypeGuard[numbers.Integral]:
    return isinstance(value, numbers.Integral) and not isinstance(value, (bool, np.bool_))


def _is_number(value: object) -> TypeGuard[numbers.Real]:
    """A finite real (numpy scalars too: learners' hyper-parameters may be numpy numbers)."""
    return (
        isinstance(value, numbers.Real)
        and not isinstance(value, (bool, np.bool_))
        and math.isfinite(value)
    )


def _fmt(v: float) -> str:
    return str(int(v)) if float(v).is_integer() else str(v)


@dataclass(frozen=True)
class Interval:
    """A number of ``kind`` (``int`` or ``float``: finite, never a bool) in the interval from
    ``low`` to ``high`` (``None``: unbounded), ends closed as ``closed`` says.

    ``text`` is how the error reads after "must be" (default: derived, ``> 0``, ``in 16..512``,
    ``in [0, 1)``); ``unit`` follows the bounds in the derived text (``pixels``).
    """

    kind: type
    low: float | None = None
    high: float | None = None
    closed: Literal["both", "left", "right", "neither"] = "both"
    text: str | None = None
    unit: str = ""

    def holds(self, value: object) -> bool:
        kind_ok = _is_int(value) if self.kind is int else _is_number(value)
        if not (kind_ok and isinstance(value, numbers.Real)):
            return False
        left = self.closed in ("both", "left")
        right = self.closed in ("both", "right")
        # value >= low (> low), as numbers.Real declares only < and <= (value is finite)
        if self.low is not None and (value < self.low if left else value <= self.low):
            return False
        return self.high is None or (value <= self.high if right else value < self.high)

    def describe(self, value: object) -> str:
        if self.text is not None:
            return self.text
        unit = f" {self.unit}" if self.unit else ""
        left = self.closed in ("both", "left")
        right = self.closed in ("both", "right")
        if self.low is not None and self.high is not None:
            if self.kind is int and left and right:
                return f"in {_fmt(self.low)}..{_fmt(self.high)}{unit}"
            opening, closing = "[" if left else "(", "]" if right else ")"
            return f"in {opening}{_fmt(self.low)}, {_fmt(self.high)}{closing}{unit}"
        if self.low is not None:
            return f"{'>=' if left else '>'} {_fmt(self.low)}{unit}"
        if self.high is not None:
            return f"{'<=' if right else '<'} {_fmt(self.high)}{unit}"
        return "an integer" if self.kind is int else "a finite number"


@dataclass(frozen=True)
class Pair:
    """An inclusive ``(lo, hi)`` integer range with ``low <= lo <= hi`` (and ``hi <= high``)."""

    low: int
    high: int | None = None

    def holds(self, value: object) -> bool:
        if not (
            isinstance(value, (tuple, list)) and len(value) == 2 and all(_is_int(v) for v in value)
        ):
            return False
        lo, hi = value
        return self.low <= lo <= hi and (self.high is None or hi <= self.high)

    def describe(self, value: object) -> str:
        upper = f" <= {self.high}" if self.high is not None else ""
        got = (
            f"[{value[0]}, {value[1]}]"
            if isinstance(value, (tuple, list)) and len(value) == 2
            else repr(value)
        )
        return f"[lo, hi] with {self.low} <= lo <= hi{upper}, got {got}"


@dataclass(frozen=True)
class Finite:
    """A sequence of finite numbers."""

    def holds(self, value: object) -> bool:
        return isinstance(value, (tuple, list)) and all(_is_number(v) for v in value)

    def describe(self, value: object) -> str:
        return "finite numbers"


@dataclass(frozen=True)
class FilePath:
    """A file path: a string that is not empty or blank (whether the file exists is checked
    where it is used)."""

    def holds(self, value: object) -> bool:
        return isinstance(value, str) and bool(value.strip())

    def describe(self, value: object) -> str:
        return "a file path"


@dataclass(frozen=True)
class Options:
    """One of the names ``names()`` returns (a registry read when checked: force tables, ACS
    strategies, backbones), spelled ``what`` in the error."""

    names: Callable[[], Sequence[str]]
    what: str

    def holds(self, value: object) -> bool:
        return value in self.names()

    def describe(self, value: object) -> str:
        return f"unknown {self.what} {value!r}; choose one of: {', '.join(self.names())}"


def _message(key: str, constraint: Constraint, value: object) -> str:
    if isinstance(constraint, Options):
        return f"{key}: {constraint.describe(value)}"
    if isinstance(constraint, Pair):
        return f"{key}: expected {constraint.describe(value)}"
    got = list(value) if isinstance(value, tuple) else value
    return f"{key}: must be {constraint.describe(value)}, got {got!r}"


@runtime_checkable
class HasConstraints(Protocol):
    """A config section with a declared constraint table."""

    _parameter_constraints: ClassVar[ConstraintTable]


def check_constraints(config: object, prefix: str = "") -> None:
    """Check every field of dataclass ``config`` named in its class's ``_parameter_constraints``
    table; the first value that satisfies none of its constraints is a ConfigError naming
    ``prefix.field``. A table entry naming no field is a programming error (ValueError)."""
    if not (dataclasses.is_dataclass(config) and isinstance(config, HasConstraints)):
        raise TypeError(f"{type(config).__name__} is not a dataclass with _parameter_constraints")
    table = type(config)._parameter_constraints
    names = {f.name for f in fields(config)}
    unknown = sorted(set(table) - names)
    if unknown:
        raise ValueError(
            f"{type(config).__name__}._parameter_constraints names no field {unknown[0]!r}"
        )
    check_values(config, table, prefix)


def check_values(values: object, table: ConstraintTable, prefix: str = "") -> None:
    """Check the attributes of ``values`` named in ``table`` (see :func:`check_constraints`)."""
    for name, allowed in table.items():
        # the table names the attributes to check: reading them by name is what it is for
        value = getattr(values, name)
        if value is None and None in allowed:
            continue
        real = [c for c in allowed if c is not None]
        if any(c.holds(value) for c in real):
            continue
        key = f"{prefix}.{name}" if prefix else name
        raise ConfigError(_message(key, real[0], value))
