"""Declared parameter constraints (fiasco_sim.constraints): every table entry of every task
section rejects a bad value with a one-line error naming the dotted key."""

from __future__ import annotations

import dataclasses
import math
from typing import Any, ClassVar

import pytest

from fiasco_sim.config import from_mapping
from fiasco_sim.constraints import FilePath, Finite, Interval, Options, Pair, check_constraints
from fiasco_sim.errors import ConfigError
from fiasco_sim.task import SECTIONS


def _bad_value(constraint: Any, default: Any) -> Any:
    """A value of the field's type that breaks ``constraint``."""
    if isinstance(constraint, Interval):
        if constraint.low is not None:
            return constraint.kind(constraint.low) - (
                1 if constraint.closed in ("both", "left") else 0
            )
        return constraint.kind(constraint.high) + 1
    if isinstance(constraint, Pair):
        return [constraint.low + 1, constraint.low]  # hi < lo
    if isinstance(constraint, Options):
        return "no_such_name"
    if isinstance(constraint, FilePath):
        return "  "
    if isinstance(constraint, Finite):
        return [0.0, math.nan, 0.0] if default is None else [math.nan] * len(default)
    raise AssertionError(f"no bad value for {constraint!r}")


CASES = [
    (section, name, allowed[0])
    for section, cls in SECTIONS.items()
    for name, allowed in cls._parameter_constraints.items()
]


def test_every_section_declares_a_table() -> None:
    assert all(
        isinstance(getattr(cls, "_parameter_constraints", None), dict) for cls in SECTIONS.values()
    )
    assert len(CASES) > 50  # the ~50 hand-written checks the tables replace, and a few more


@pytest.mark.parametrize("section, name, constraint", CASES, ids=[f"{s}.{n}" for s, n, _ in CASES])
def test_each_constraint_rejects_a_bad_value_naming_the_key(
    section: str, name: str, constraint: Any
) -> None:
    cls = SECTIONS[section]
    default = {f.name: f.default for f in dataclasses.fields(cls)}[name]
    data: dict[str, Any] = {name: _bad_value(constraint, default)}
    if section == "world" and name == "n_classes":
        data["n_containers"] = 8  # (the store check would name n_containers otherwise)
    with pytest.raises(ConfigError) as info:
        from_mapping(cls, data, prefix=section)
    message = str(info.value)
    assert message.startswith(f"{section}.{name}: ") and "\n" not in message


def test_defaults_satisfy_every_table() -> None:
    for section, cls in SECTIONS.items():
        check_constraints(cls(), section)


def test_messages_read_as_before() -> None:
    from fiasco_sim.experiment.config import LearnerConfig, ProtocolConfig
    from fiasco_sim.navigation.config import NavigationConfig

    cases = [
        (ProtocolConfig, {"interval_s": 0}, "protocol.interval_s: must be > 0, got 0.0"),
        (
            ProtocolConfig,
            {"procedural_image_size": 8},
            "protocol.procedural_image_size: must be in 16..512, got 8",
        ),
        (
            ProtocolConfig,
            {"initial_weights": [3, 2]},
            "protocol.initial_weights: expected [lo, hi] with 1 <= lo <= hi, got [3, 2]",
        ),
        (LearnerConfig, {"shrinkage": 0.0}, "learner.shrinkage: must be in (0, 1], got 0.0"),
        (LearnerConfig, {"epochs": 0}, "learner.epochs: must be an integer >= 1, got 0"),
        (
            NavigationConfig,
            {"stuck_window": -1.0},
            "navigation.stuck_window: must be a positive number, got -1.0",
        ),
        (
            NavigationConfig,
            {"escape_exclusion_deg": 180.0},
            "navigation.escape_exclusion_deg: must be in [0, 180), got 180.0",
        ),
    ]
    for cls, data, message in cases:
        with pytest.raises(ConfigError) as info:
            from_mapping(cls, data, prefix=cls.__name__.removesuffix("Config").lower())
        assert str(info.value) == message
    with pytest.raises(
        ConfigError,
        match=r"^learner\.acs: unknown ACS strategy 'bogus'; choose one of: low_class_weight",
    ):
        from_mapping(LearnerConfig, {"acs": "bogus"}, prefix="learner")


def test_numbers_must_be_finite_and_not_bools() -> None:
    positive = Interval(float, 0, None, closed="neither")
    assert positive.holds(0.5) and positive.holds(3)
    assert not any(positive.holds(v) for v in (math.inf, math.nan, True, "1", None))
    assert Interval(int, 1).holds(4) and not Interval(int, 1).holds(4.0)
    assert Interval(int, 1, 8).describe(0) == "in 1..8"
    assert Interval(float, 0, 1, closed="left").describe(0) == "in [0, 1)"


def test_a_table_entry_naming_no_field_is_a_programming_error() -> None:
    @dataclasses.dataclass(frozen=True)
    class Broken:
        size: int = 1
        _parameter_constraints: ClassVar[dict[str, list[Any]]] = {"szie": [Interval(int, 1)]}

    with pytest.raises(ValueError, match="names no field 'szie'"):
        check_constraints(Broken())


def test_cross_key_rules_stay_in_validate() -> None:
    from fiasco_sim.navigation.config import NavigationConfig
    from fiasco_sim.sim.config import SimConfig

    with pytest.raises(ConfigError, match=r"^navigation\.d_close: must be smaller than d_far"):
        from_mapping(NavigationConfig, {"d_close": 7.0}, prefix="navigation")
    with pytest.raises(
        ConfigError, match=r"^sim\.control_period: must be at least one physics step"
    ):
        from_mapping(SimConfig, {"timestep": 0.01, "control_period": 0.005}, prefix="sim")
