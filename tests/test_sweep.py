"""Sweep mechanics: grid planning, atomic records, resume after a kill, summary and plot.

The run function here (``synthetic_runner``) stands in for an episode so the sweep's own
behaviour (parallel workers, resume, partial files, aggregation) is tested in seconds; the
real episode runner is exercised by tests/test_protocols.py.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from fiasco_sim.errors import FiascoError
from fiasco_sim.experiment.record import EpisodeLog, environment_info, read_record
from fiasco_sim.experiment.sweep import (
    RunSpec,
    collect_records,
    parse_list,
    plan_runs,
    record_dir,
    run_sweep,
)

RUNNER = "test_sweep:synthetic_runner"
TESTS = Path(__file__).resolve().parent


def synthetic_runner(spec: RunSpec, run_dir: Path | None) -> dict:
    """A deterministic record from the spec (seeded curve); sleeps to simulate work."""
    time.sleep(float(os.environ.get("SWEEP_TEST_SLEEP", "0")))
    rng = np.random.default_rng([spec.seed, len(spec.acs), len(spec.learner)])
    acc = np.clip(np.cumsum(rng.uniform(0, 0.1, size=5)), 0, 1)
    log = EpisodeLog(x_unit="s")
    for i, a in enumerate(acc):
        log.add_point(120.0 * i, float(a))
        log.add_collected(120.0 * i, 2 * i + spec.seed)
        log.add_update(120.0 * i, 3, 3 * (i + 1), 0.001)
    log.sim_time_s = 600.0
    log.time_escaping_s, log.time_exploring_s = 10.0 * (spec.seed + 1), 100.0
    return log.to_record(
        task=spec.task,
        seed=spec.seed,
        labels={"protocol": "interval", **spec.labels()},
        config={
            "mark": os.environ.get("FIASCO_TEST_MARK"),
            "threads": os.environ.get("LP_NUM_THREADS"),
        },
        environment=environment_info(),
        wall_time_s=0.0,
    )


def grid(seeds: int = 3) -> list[RunSpec]:
    return plan_runs(
        "store_procedural",
        learners=["fiasco", "svm"],
        acs=["uniform", "redistrict"],
        navs=["potential_field"],
        seeds=list(range(seeds)),
    )


def test_plan_runs_pairs_redistrict_with_svm_only() -> None:
    runs = grid(2)
    assert len(runs) == 6
    assert {(r.learner, r.acs) for r in runs} == {
        ("fiasco", "uniform"),
        ("svm", "uniform"),
        ("svm", "redistrict"),
    }
    assert len({r.run_id for r in runs}) == 6
    with pytest.raises(FiascoError, match="empty"):
        plan_runs("t", learners=["fiasco"], acs=["redistrict"], navs=["astar"], seeds=[0])


def test_parse_list() -> None:
    assert parse_list("all", ["a", "b"], "mode") == ["a", "b"]
    assert parse_list("b, a", ["a", "b"], "mode") == ["b", "a"]
    with pytest.raises(FiascoError, match="unknown mode 'c'"):
        parse_list("a,c", ["a", "b"], "mode")


def test_sweep_writes_records_summary_plot_and_resumes(tmp_path, monkeypatch) -> None:
    monkeypatch.syspath_prepend(str(TESTS))
    runs = grid(3)
    result = run_sweep(runs, tmp_path, workers=1, runner=RUNNER, progress=False)
    assert sorted(result.completed) == sorted(r.run_id for r in runs) and not result.failed
    assert (tmp_path / "summary.csv").is_file() and (
        tmp_path / "accuracy.png"
    ).stat().st_size > 1000
    assert (tmp_path / "collected.png").stat().st_size > 1000
    summary = (tmp_path / "summary.csv").read_text()
    assert len(summary.splitlines()) == 1 + 3
    import csv

    row = next(csv.DictReader(summary.splitlines()))
    # seeds 0-2 end with 8, 9, 10 classes; escaping 10, 20, 30 s
    assert (
        float(row["classes_collected_mean"]) == 9.0 and float(row["classes_collected_min"]) == 8.0
    )
    assert (
        float(row["time_escaping_mean_s"]) == 20.0 and float(row["time_exploring_mean_s"]) == 100.0
    )
    # a stale temp file and a truncated record (what a kill can leave) are cleaned / rerun
    victim = record_dir(tmp_path, runs[0]) / "record.json"
    victim.write_text(victim.read_text()[:100])
    stale = record_dir(tmp_path, runs[1]) / ".record.json.abcd.tmp.json"
    stale.write_text("{")
    again = run_sweep(runs, tmp_path, workers=1, runner=RUNNER, progress=False)
    assert again.completed == [runs[0].run_id]
    assert len(again.skipped) == len(runs) - 1
    assert not stale.exists()
    assert (tmp_path / "summary.csv").read_text() == summary


def test_bad_check_writes_nothing(tmp_path) -> None:
    def check(spec: RunSpec) -> None:
        raise FiascoError("learner.acs: unknown")

    with pytest.raises(FiascoError, match="learner.acs"):
        run_sweep(grid(1), tmp_path / "out", runner=RUNNER, progress=False, check=check)
    assert not (tmp_path / "out").exists()


def test_ray_backend_without_ray_is_a_clear_error(tmp_path, monkeypatch) -> None:
    import importlib.util

    real = importlib.util.find_spec
    monkeypatch.setattr(
        importlib.util, "find_spec", lambda name, *a: None if name == "ray" else real(name, *a)
    )
    with pytest.raises(FiascoError, match=r"pip install 'fiasco-sim\[ray\]'"):
        run_sweep(grid(1), tmp_path / "out", backend="ray", runner=RUNNER, progress=False)
    assert not (tmp_path / "out").exists()


def test_ray_backend_on_a_local_instance_matches_the_process_backend(tmp_path, monkeypatch) -> None:
    """The same grid on a local Ray instance (2 CPUs) and in worker processes: same records
    (apart from wall times), same summary, same worker settings; a rerun skips everything."""
    pytest.importorskip("ray")
    monkeypatch.syspath_prepend(str(TESTS))
    monkeypatch.setenv(
        "PYTHONPATH", os.pathsep.join([str(TESTS), os.environ.get("PYTHONPATH", "")])
    )
    monkeypatch.setenv("FIASCO_TEST_MARK", "from the driver")
    runs = grid(2)
    on_ray = run_sweep(
        runs, tmp_path / "ray", workers=2, backend="ray", runner=RUNNER, progress=False
    )
    assert sorted(on_ray.completed) == sorted(r.run_id for r in runs) and not on_ray.failed
    run_sweep(runs, tmp_path / "proc", workers=2, runner=RUNNER, progress=False)
    assert (tmp_path / "ray" / "summary.csv").read_text() == (
        tmp_path / "proc" / "summary.csv"
    ).read_text()
    for spec in runs:
        a = read_record(record_dir(tmp_path / "ray", spec) / "record.json")
        b = read_record(record_dir(tmp_path / "proc", spec) / "record.json")
        assert a["curve"] == b["curve"] and a["run_spec"] == b["run_spec"]
        # the workers got the driver's FIASCO_* settings and one thread each
        assert a["config"] == b["config"] == {"mark": "from the driver", "threads": "1"}
    again = run_sweep(
        runs, tmp_path / "ray", workers=2, backend="ray", runner=RUNNER, progress=False
    )
    assert not again.completed and len(again.skipped) == len(runs)


def test_ray_failures_are_said_plainly(tmp_path) -> None:
    """A run's own exception comes out of Ray's wrapper; a run lost with its worker or node is
    named as lost, with the retries spent and what to do; a negative retry count is refused."""
    ray_exceptions = pytest.importorskip("ray.exceptions")
    from fiasco_sim.experiment.sweep import RunLost, _ray_failure

    own = FiascoError("learner.acs: unknown")
    assert _ray_failure(ray_exceptions.RayTaskError("_execute", "traceback", own), 3) is own
    lost = _ray_failure(ray_exceptions.NodeDiedError("node 127.0.0.2 died"), 3)
    assert isinstance(lost, RunLost)
    assert str(lost) == (
        "lost with its Ray worker or node (NodeDiedError) after 4 tries; "
        "rerun the sweep to run it again"
    )
    assert "after 1 try (no retries)" in str(_ray_failure(ray_exceptions.WorkerCrashedError(), 0))
    with pytest.raises(FiascoError, match="--ray-retries must be an integer >= 0"):
        run_sweep(
            grid(1), tmp_path / "out", backend="ray", runner=RUNNER, progress=False, ray_retries=-1
        )
    assert not (tmp_path / "out").exists()


def test_ray_retries_needs_the_ray_backend(capsys) -> None:
    from fiasco_sim.cli import main

    assert main(["sweep", "lab_procedural", "--quiet", "--ray-retries", "2"]) == 2
    assert "--ray-retries is only used with --backend ray" in capsys.readouterr().err
    assert (
        main(["sweep", "lab_procedural", "--quiet", "--backend", "ray", "--ray-retries", "-1"]) == 2
    )
    assert "--ray-retries must be >= 0" in capsys.readouterr().err


_SCRIPT = textwrap.dedent("""
    import sys
    sys.path.insert(0, {tests!r})
    from test_sweep import grid
    from fiasco_sim.experiment.sweep import run_sweep
    run_sweep(grid(4), {out!r}, workers=2, runner="test_sweep:synthetic_runner", progress=False)
""")


def _start(out: Path, sleep: str) -> subprocess.Popen:
    env = dict(os.environ, SWEEP_TEST_SLEEP=sleep)
    return subprocess.Popen(
        [sys.executable, "-c", _SCRIPT.format(tests=str(TESTS), out=str(out))],
        env=env,
        start_new_session=True,
    )


@pytest.mark.slow
def test_killed_sweep_resumes_to_the_same_summary(tmp_path) -> None:
    """SIGKILL the whole sweep (driver and workers) part-way, restart, compare with a clean run."""
    killed = tmp_path / "killed"
    proc = _start(killed, "0.4")
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        done = list(killed.glob("runs/*/record.json"))
        if len(done) >= 2:
            break
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    n_before = len(list(killed.glob("runs/*/record.json")))
    assert 2 <= n_before < 12, n_before
    assert not (killed / "summary.csv").exists()
    for p in killed.glob("runs/*/record.json"):
        assert read_record(p) is not None  # every record left behind is complete
    assert _start(killed, "0").wait(timeout=120) == 0
    clean = tmp_path / "clean"
    assert _start(clean, "0").wait(timeout=120) == 0
    assert len(list(killed.glob("runs/*/record.json"))) == 12
    assert not list(killed.rglob(".*tmp*"))
    assert (killed / "summary.csv").read_text() == (clean / "summary.csv").read_text()


def test_report_cli_writes_table_and_figures(tmp_path, monkeypatch, capsys) -> None:
    from fiasco_sim.cli import main

    monkeypatch.syspath_prepend(str(TESTS))
    run_sweep(grid(2), tmp_path, runner=RUNNER, progress=False)
    (tmp_path / "summary.csv").unlink()
    assert main(["report", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "| store_procedural | interval | dataset | svm | redistrict |" in out
    assert "escaping s" in out and "classes collected (min)" in out
    for name in ("report.md", "summary.csv", "accuracy.png", "collected.png", "cost.png"):
        assert (tmp_path / name).stat().st_size > 100, name
    assert main(["report", str(tmp_path / "nothing")]) == 2
    empty = tmp_path / "empty"
    empty.mkdir()
    assert main(["report", str(empty)]) == 2
    assert list(empty.iterdir()) == []


@pytest.mark.slow
def test_sweep_cli_with_real_episodes(tmp_path, capsys) -> None:
    """The sweep command on real (tiny) episodes: a record per run, summary rows per
    configuration; a resume reuses every record, except one made under another config."""
    import json

    import torch

    from fiasco_sim.cli import main

    torch.set_num_threads(1)
    small = [
        "world.n_classes=6",
        "protocol.n_intervals=1",
        "protocol.interval_s=20",
        "protocol.procedural_train_per_class=6",
        "protocol.procedural_test_per_class=2",
        "protocol.procedural_image_size=64",
        "sim.timestep=0.02",
        "sim.control_period=0.1",
    ]
    args = [
        "sweep",
        "lab_procedural",
        "--learner",
        "fiasco,svm",
        "--acs",
        "uniform,redistrict",
        "--seeds",
        "2",
        "--workers",
        "2",
        "--out",
        str(tmp_path),
        "--quiet",
    ]
    for item in small:
        args += ["--set", item]
    assert main(args) == 0
    records = sorted(tmp_path.glob("runs/*/record.json"))
    assert len(records) == 6  # fiasco-uniform, svm-uniform, svm-redistrict x 2 seeds
    rows = (tmp_path / "summary.csv").read_text().splitlines()
    assert len(rows) == 1 + 3
    assert all(",2," in row for row in rows[1:])  # two runs per configuration
    capsys.readouterr()
    assert main(args) == 0  # resume: nothing to do, same summary
    assert "0 runs done, 6 already finished" in capsys.readouterr().out
    assert (tmp_path / "summary.csv").read_text().splitlines() == rows
    # a record made before a default changed (here: its config says another look rate)
    old = records[0]
    made = json.loads(old.read_text())
    made["config"]["protocol"]["perception_hz"] = 2.0 + made["config"]["protocol"]["perception_hz"]
    old.write_text(json.dumps(made))
    assert main(args) == 0
    out = capsys.readouterr().out
    assert "1 runs done, 5 already finished" in out and "rerun, not reused" in out
    assert json.loads(old.read_text())["config"] != made["config"]
    assert (tmp_path / "summary.csv").read_text().splitlines() == rows
    bad = list(args)
    bad[bad.index("uniform,redistrict")] = "uniform,teleport"
    assert main(bad) == 2


def test_changed_overrides_rerun(tmp_path, monkeypatch) -> None:
    """A record made with other --set overrides is not taken as finished."""
    monkeypatch.syspath_prepend(str(TESTS))
    runs = grid(1)
    run_sweep(runs, tmp_path, runner=RUNNER, progress=False)
    changed = [
        RunSpec(r.task, r.learner, r.acs, r.nav, r.seed, r.source, ("protocol.n_intervals=3",))
        for r in runs
    ]
    again = run_sweep(changed, tmp_path, runner=RUNNER, progress=False)
    assert sorted(again.completed) == sorted(r.run_id for r in runs) and not again.skipped


def test_records_made_under_another_config_rerun(tmp_path, monkeypatch) -> None:
    """With ``current_config``, a record whose config is not the one its spec resolves to now is
    rerun (listed as stale) and left out of the summary until it is."""
    monkeypatch.syspath_prepend(str(TESTS))
    runs = grid(1)
    ids = sorted(r.run_id for r in runs)

    def now(spec: RunSpec) -> dict:
        return {
            "mark": os.environ.get("FIASCO_TEST_MARK"),
            "threads": os.environ.get("LP_NUM_THREADS"),
        }

    monkeypatch.setenv("FIASCO_TEST_MARK", "old")
    run_sweep(runs, tmp_path, runner=RUNNER, progress=False, current_config=now)
    same = run_sweep(runs, tmp_path, runner=RUNNER, progress=False, current_config=now)
    assert sorted(same.skipped) == ids and not same.stale and not same.completed
    monkeypatch.setenv("FIASCO_TEST_MARK", "new")
    assert not collect_records(tmp_path, runs, now) and len(collect_records(tmp_path, runs)) == 3
    again = run_sweep(runs, tmp_path, runner=RUNNER, progress=False, current_config=now)
    assert sorted(again.stale) == ids and sorted(again.completed) == ids and not again.skipped
    assert all(read_record(record_dir(tmp_path, r))["config"]["mark"] == "new" for r in runs)
    assert not run_sweep(runs, tmp_path, runner=RUNNER, progress=False).stale  # no check, no stale


def test_plot_styles_pair_learners_by_line_style_and_strategies_by_colour() -> None:
    from fiasco_sim.experiment.aggregate import varying_positions
    from fiasco_sim.experiment.plots import _line_styles

    keys = [
        ("t", "interval", "dataset", learner, acs, "potential_field")
        for learner, acs in [("fiasco", "uniform"), ("svm", "uniform"), ("svm", "redistrict")]
    ]
    styles = _line_styles(keys, varying_positions(keys))
    assert styles[keys[0]][0] == styles[keys[1]][0] != styles[keys[2]][0]  # colour: the strategy
    assert styles[keys[0]][1] != styles[keys[1]][1] == styles[keys[2]][1]  # line style: the learner
    one_field = [("t", "interval", "dataset", "fiasco", acs, "astar") for acs in ("a", "b", "c")]
    one = _line_styles(one_field, varying_positions(one_field))
    assert {d for _, d in one.values()} == {"-"} and len({c for c, _ in one.values()}) == 3
