"""An honest progress bar: the episode's bar starts once the setup (feature bank, test set,
with their own bars) is done, so its first interval and its ETA time the episode alone."""

from __future__ import annotations

import types
from typing import Any

import pytest

import fiasco_sim.experiment.runner as runner
from fiasco_sim.experiment.assembly import PROTOCOLS, ProtocolEntry


class _Stop(Exception):
    pass


def test_run_episode_calls_on_start_after_the_build_and_before_the_protocol(monkeypatch) -> None:
    events: list[str] = []
    monkeypatch.setattr(runner, "_detector", lambda run: None)
    monkeypatch.setattr(
        runner,
        "build_world",
        lambda run: events.append("world") or types.SimpleNamespace(scene=None),
    )
    import fiasco_sim.sim

    monkeypatch.setattr(
        fiasco_sim.sim, "RobotSim", lambda *a, **k: types.SimpleNamespace(close=lambda: None)
    )

    def build(*args: Any, **kwargs: Any) -> Any:
        events.append("episode built")  # the feature bank / test set are built in here
        return types.SimpleNamespace(ep=None)

    def protocol(ep: Any) -> Any:
        events.append("protocol")
        raise _Stop

    monkeypatch.setattr(runner, "build_episode", build)
    monkeypatch.setitem(
        PROTOCOLS, "interval", ProtocolEntry(protocol, "interval", lambda p: p.n_intervals)
    )
    with pytest.raises(_Stop):
        runner.run_episode(
            runner.resolve("store_procedural"), on_start=lambda: events.append("start")
        )
    assert events == ["world", "episode built", "start", "protocol"]


def test_the_cli_starts_the_episode_bar_when_the_episode_starts(monkeypatch, tmp_path) -> None:
    import tqdm

    from fiasco_sim import cli

    events: list[str] = []

    class Bar:
        def __init__(self, total: int, desc: str, unit: str, disable: bool) -> None:
            events.append(f"bar {total} {unit}")
            self.n = 0

        def update(self, k: int) -> None:
            self.n += k
            events.append(f"update {self.n}")

        def set_postfix(self, **kw: Any) -> None:
            pass

        def close(self) -> None:
            events.append("close")

    def fake_run_episode(
        run: Any, *, on_start: Any, on_progress: Any, **kwargs: Any
    ) -> dict[str, Any]:
        events.append("setup")
        on_start()
        log = types.SimpleNamespace(curve_accuracy=[0.5])
        on_progress(1, 3, log)
        raise _Stop

    monkeypatch.setattr(tqdm, "tqdm", Bar)
    monkeypatch.setattr(runner, "run_episode", fake_run_episode)
    with pytest.raises(_Stop):
        cli.main(["run", "--set", "protocol.n_intervals=3", "--out", str(tmp_path / "out")])
    assert events == ["setup", "bar 3 interval", "update 1", "close"]
