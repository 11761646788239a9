"""The registries a run is assembled from (experiment/assembly.py): protocols and instance
sources by name, matching the names a task file may give."""

from __future__ import annotations

import typing

import pytest

from fiasco_sim.errors import FiascoError
from fiasco_sim.experiment.assembly import (
    INSTANCE_SOURCES,
    PROTOCOLS,
    protocol_entry,
    register_protocol,
    register_source,
    source_entry,
)
from fiasco_sim.experiment.config import ProtocolConfig


def _choices(field: str) -> set[str]:
    return set(typing.get_args(typing.get_type_hints(ProtocolConfig)[field]))


def test_every_protocol_and_source_a_task_may_name_is_registered() -> None:
    assert set(PROTOCOLS) == _choices("protocol") == {"interval", "request"}
    assert set(INSTANCE_SOURCES) == _choices("source") == {"dataset", "camera"}


def test_the_shipped_entries() -> None:
    from fiasco_sim.experiment.interval import run_interval
    from fiasco_sim.experiment.request import run_request

    interval, request = protocol_entry("interval"), protocol_entry("request")
    assert interval.run is run_interval and request.run is run_request
    protocol = ProtocolConfig(n_intervals=7, n_requests=11)
    assert (interval.unit, interval.length(protocol)) == ("interval", 7)
    assert (request.unit, request.length(protocol)) == ("request", 11)
    dataset, camera = source_entry("dataset"), source_entry("camera")
    assert (dataset.uses_pool, dataset.uses_detector) == (
        True,
        False,
    )  # the pool is the source; the oracle
    assert (camera.uses_pool, camera.uses_detector) == (
        False,
        True,
    )  # rendered crops; protocol.detector


def test_unknown_names_and_double_registration_are_one_line_errors() -> None:
    with pytest.raises(
        FiascoError, match=r"unknown protocol 'survey' \(known: interval, request\)"
    ):
        protocol_entry("survey")
    with pytest.raises(
        FiascoError, match=r"unknown instance source 'lidar' \(known: camera, dataset\)"
    ):
        source_entry("lidar")
    with pytest.raises(FiascoError, match="protocol 'interval' is registered twice"):
        register_protocol("interval", unit="interval", length=len)(lambda ep: ep)
    with pytest.raises(FiascoError, match="instance source 'camera' is registered twice"):
        register_source("camera")(lambda inputs: inputs)
    assert set(PROTOCOLS) == {"interval", "request"} and set(INSTANCE_SOURCES) == {
        "dataset",
        "camera",
    }
