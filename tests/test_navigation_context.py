"""The mode context's parts the modes use through methods (navigation/context.py): the scan
memory, the escape's minimum test and restart, and the followed leg."""

from __future__ import annotations

import math

import numpy as np

from fiasco_sim.navigation.command import CommandState, Observation
from fiasco_sim.navigation.config import NavigationConfig
from fiasco_sim.navigation.context import ModeContext, ScanMemory
from fiasco_sim.navigation.potential_field import EscapePhase, LocalMinimumEscape
from fiasco_sim.navigation.registry import make_navigator

ANGLES = np.linspace(-math.pi, math.pi, 36, endpoint=False)


def _obs(t: float, x: float) -> Observation:
    return Observation(t, np.array([x, 0.0, 0.0]), np.full(36, 5.0 + x), ANGLES).checked()


def test_scans_with_is_what_remembering_would_give_and_remembers_nothing() -> None:
    memory = ScanMemory(3)
    for k in range(5):
        memory.remember(_obs(k, float(k)))
    before = memory.scans()
    new = _obs(9.0, 9.0)
    with_new = memory.scans_with(new)
    assert [float(p[0]) for p, _, _ in before] == [2.0, 3.0, 4.0]
    assert len(memory.scans()) == 3 and all(
        np.array_equal(a[1], b[1]) for a, b in zip(memory.scans(), before, strict=True)
    )
    memory.remember(new)
    assert (
        [float(p[0]) for p, _, _ in with_new]
        == [float(p[0]) for p, _, _ in memory.scans()]
        == [3.0, 4.0, 9.0]
    )


def test_in_minimum_says_when_the_next_update_starts_an_escape() -> None:
    esc = LocalMinimumEscape(0.5, 3.0, 2.0, 0.5, np.random.default_rng(0))
    esc.reset(np.zeros(2), 0.0)
    seen = []
    for k in range(40):
        t = 0.1 * k
        due = esc.in_minimum((0.1, 0.0), t)
        esc.update(np.array([0.1, 0.0]), t)
        seen.append((due, esc.phase))
        if esc.phase != EscapePhase.IDLE:
            break
    assert [d for d, _ in seen[:-1]] == [False] * (len(seen) - 1)
    assert seen[-1][0] and seen[-1][1] != EscapePhase.IDLE and esc.count == 1
    esc.restart((4.0, 1.0), 10.0)
    assert esc.phase == EscapePhase.IDLE and esc.count == 0
    assert not esc.in_minimum((4.0, 1.0), 12.9) and esc.in_minimum((4.0, 1.0), 13.0)
    assert not esc.in_minimum((0.0, 0.0), 13.0)  # away from the new anchor
    assert np.array_equal(esc.start, np.zeros(2))  # escapes still return to the leg's start


def test_a_leg_ends_on_arrival_and_the_context_forgets_it() -> None:
    ctx = ModeContext(NavigationConfig(), np.random.default_rng(0))
    ctx.begin(np.zeros(2), 0.0)
    path = np.array([[0.0, 0.0], [0.5, 0.0]])
    ctx.start_leg(path, (7, np.array([0.6, 0.0])), 0.0)
    assert ctx.leg is not None
    cmd, ended = ctx.follow_leg(_obs(0.0, 0.0), CommandState.FOLLOW)
    assert not ended and ctx.leg is not None and cmd.state == CommandState.FOLLOW and cmd.vx > 0
    cmd, ended = ctx.follow_leg(_obs(0.1, 0.5), CommandState.FOLLOW)
    assert ended and ctx.leg is None and cmd.arrived and ctx.counters["arrivals"] == 1
    # the item just reached is not chosen again
    seen = Observation(
        0.2,
        np.array([0.5, 0.0, 0.0]),
        np.full(36, 5.0),
        ANGLES,
        np.array([[0.6, 0.0]]),
        np.array([0]),
        np.array([7]),
    ).checked()
    ctx.forces = {0: -20.0}
    assert ctx.choose_target(seen) is None


def test_the_navigator_hands_its_mode_the_context_it_keeps() -> None:
    nav = make_navigator(NavigationConfig(mode="hybrid"), np.random.default_rng(0))
    assert nav.mode.ctx is nav.context and nav.mode.field.ctx is nav.context  # type: ignore[attr-defined]
    assert nav.counters is nav.context.counters and nav.escape is nav.context.escape
