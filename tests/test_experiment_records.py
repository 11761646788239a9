"""Protocol/learner config sections, the run record schema and the aggregation statistics."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from fiasco_sim.config import from_mapping
from fiasco_sim.errors import ConfigError, FiascoError
from fiasco_sim.experiment.aggregate import mean_std_ci, summary_rows, write_summary_csv
from fiasco_sim.experiment.config import LearnerConfig, ProtocolConfig
from fiasco_sim.experiment.record import (
    EpisodeLog,
    check_record,
    environment_info,
    read_record,
    without_timings,
    write_record,
)


def make_record(
    seed: int = 0, acc: tuple[float, ...] = (0.1, 0.3, 0.5), learner: str = "fiasco"
) -> dict:
    log = EpisodeLog(x_unit="s")
    for i, a in enumerate(acc):
        log.add_point(120.0 * i, a)
        log.add_update(120.0 * i, 5, 5 * (i + 1), 0.01 * (i + 1))
    log.count_examples("apple", 7)
    log.distance_driven_m = 12.5
    log.sim_time_s = 120.0 * len(acc)
    return log.to_record(
        task="store_procedural",
        seed=seed,
        labels={
            "protocol": "interval",
            "learner": learner,
            "acs": "uniform",
            "nav": "potential_field",
            "source": "dataset",
        },
        config={"protocol": {"interval_s": 120.0}},
        environment=environment_info(),
        wall_time_s=1.0,
    )


def test_protocol_defaults_follow_the_paper() -> None:
    cfg = from_mapping(ProtocolConfig, {}, prefix="protocol")
    assert (cfg.interval_s, cfg.n_intervals, cfg.container_examples) == (120.0, 30, (5, 9))
    assert (cfg.n_requests, cfg.request_examples, cfg.eval_every) == (60, 10, 3)


@pytest.mark.parametrize(
    ("data", "message"),
    [
        ({"interval_s": 0}, "protocol.interval_s: must be > 0"),
        ({"procedural_image_size": 8}, "protocol.procedural_image_size"),
        ({"container_examples": [9, 5]}, "protocol.container_examples"),
        ({"n_intervals": 0}, "protocol.n_intervals: must be >= 1"),
        ({"protocol": "bogus"}, "protocol.protocol: must be one of"),
        ({"interval": 3}, "unknown key protocol.interval"),
        ({"source": 3}, "protocol.source"),
    ],
)
def test_protocol_bad_values_name_the_key(data: dict, message: str) -> None:
    with pytest.raises(ConfigError, match=message.replace(".", r"\.").replace("(", r"\(")):
        from_mapping(ProtocolConfig, data, prefix="protocol")


def test_learner_validation() -> None:
    assert from_mapping(LearnerConfig, {"learner": "svm", "D": 3}, prefix="learner").D == 3.0
    with pytest.raises(ConfigError, match=r"learner\.D: must be > 0"):
        from_mapping(LearnerConfig, {"D": -1.0}, prefix="learner")
    with pytest.raises(ConfigError, match=r"learner\.n_pseudo"):
        from_mapping(LearnerConfig, {"n_pseudo": 0}, prefix="learner")
    with pytest.raises(ConfigError, match=r"learner\.backbone: unknown backbone"):
        from_mapping(LearnerConfig, {"backbone": "vgg"}, prefix="learner")
    with pytest.raises(ConfigError, match=r"learner\.acs: 'redistrict' needs the batch learner"):
        from_mapping(LearnerConfig, {"acs": "redistrict", "learner": "fiasco"}, prefix="learner")
    # the batch SVM keeps a cluster space beside its data, so cluster strategies rank it too
    assert (
        from_mapping(
            LearnerConfig, {"acs": "low_cluster_weight", "learner": "svm"}, prefix="learner"
        ).acs
        == "low_cluster_weight"
    )
    with pytest.raises(ConfigError, match=r"learner\.acs: unknown ACS strategy 'bogus'"):
        from_mapping(LearnerConfig, {"acs": "bogus"}, prefix="learner")


def test_record_round_trip_and_schema(tmp_path) -> None:
    record = make_record()
    assert check_record(record) == []
    assert record["average_incremental_accuracy"] == pytest.approx(0.3)
    assert record["final_accuracy"] == pytest.approx(0.5)
    assert record["timings"]["train_time_per_update_s"] == pytest.approx(0.02)
    path = write_record(tmp_path / "run", record)
    assert read_record(path) == json.loads(json.dumps(record))
    assert [p.name for p in (tmp_path / "run").iterdir()] == ["record.json"]


def test_schema_rejects_broken_records(tmp_path) -> None:
    record = make_record()
    bad = dict(record, final_accuracy=0.9)
    assert any("final_accuracy" in p for p in check_record(bad))
    bad = dict(record, curve=dict(record["curve"], accuracy=[0.1, 1.5, 0.2]))
    assert any("curve.accuracy" in p for p in check_record(bad))
    good = dict(record, curve=dict(record["curve"], classes_collected=[0, 3, 3]))
    assert check_record(good) == []
    for collected in (
        [0, 3],
        [0, 3, 2],
        [0, -1, 2],
        [0, 1.5, 2],
    ):  # length, decreasing, negative, not a count
        bad = dict(record, curve=dict(record["curve"], classes_collected=collected))
        assert any("curve.classes_collected" in p for p in check_record(bad)), collected
    old = {("time_stuck_s" if k == "time_escaping_s" else k): v for k, v in record.items()}
    assert "missing key time_escaping_s" in check_record(old)  # a schema-1 record is stale
    bad = {k: v for k, v in record.items() if k != "collisions"}
    assert check_record(bad) == ["missing key collisions"]
    with pytest.raises(FiascoError, match="invalid run record"):
        write_record(tmp_path / "x", bad)
    assert not (tmp_path / "x" / "record.json").exists()
    (tmp_path / "trunc").mkdir()
    (tmp_path / "trunc" / "record.json").write_text(json.dumps(record)[:200])
    assert read_record(tmp_path / "trunc") is None


def test_without_timings_ignores_wall_clock_only() -> None:
    a, b = make_record(), make_record()
    b["timings"]["wall_time_s"] = 99.0
    assert without_timings(a) == without_timings(b)
    c = make_record(acc=(0.1, 0.3, 0.6))
    assert without_timings(a) != without_timings(c)


def test_mean_std_ci_matches_t_distribution() -> None:
    values = [0.5, 0.6, 0.7, 0.8]
    mean, std, half = mean_std_ci(values)
    assert mean == pytest.approx(0.65)
    assert std == pytest.approx(np.std(values, ddof=1))
    # t_{0.975, 3} = 3.182446...
    assert half == pytest.approx(3.182446305 * std / 2.0, rel=1e-6)
    assert math.isnan(mean_std_ci([0.4])[2])


def test_summary_groups_by_configuration(tmp_path) -> None:
    records = [make_record(seed=s, acc=(0.2, 0.4 + 0.1 * s)) for s in range(3)]
    records += [make_record(seed=s, learner="svm", acc=(0.1, 0.2)) for s in range(2)]
    rows = summary_rows(records)
    assert [(r["learner"], r["n_runs"]) for r in rows] == [("fiasco", 3), ("svm", 2)]
    assert rows[0]["aia_mean"] == pytest.approx(np.mean([0.3, 0.35, 0.4]))
    assert rows[1]["aia_std"] == pytest.approx(0.0)
    path = write_summary_csv(tmp_path / "summary.csv", rows)
    lines = path.read_text().splitlines()
    assert lines[0].startswith("task,protocol,source,learner,acs,nav,n_runs,aia_mean")
    assert len(lines) == 3
