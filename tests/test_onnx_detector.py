"""The grid detector exported to ONNX and run by onnxruntime (the ``onnx`` detector), end to end.

The export is made once per test session (``fiasco-sim detector export``). On frames of the
held-out scenes that ``detector eval`` uses (seed 1), the onnx detector must give the torch
detector's boxes: the same number per frame, every coordinate within ``BOX_TOL_PX`` pixels and
every score within ``SCORE_TOL``, and identical precision / recall / mAP@0.5 and true / false
positive counts. The fast suite checks 24 of those frames (the first 12 of two of the eight
scenes: lab/procedural and store/grocery, store/procedural without the dataset), the slow test
all 400.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import onnx  # the onnx extra: scripts/setup.sh installs it, so CI runs these tests
import pytest
import torch

from fiasco_sim.cli import main
from fiasco_sim.errors import FiascoError, MissingResourceError
from fiasco_sim.perception.detector_training import DetectorDataset
from fiasco_sim.perception.grid_detector import (
    DEFAULT_WEIGHTS,
    GridDetector,
    load_weights,
    torch_threads,
)
from fiasco_sim.perception.onnx_detector import OnnxDetector

BOX_TOL_PX = 1e-3  # onnxruntime's and torch's float32 convolutions differ by ~1e-5 px here
SCORE_TOL = 1e-5


@pytest.fixture(scope="session")
def exported(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The shipped grid detector exported once per session by the CLI."""
    path = tmp_path_factory.mktemp("onnx") / "grid_detector.onnx"
    assert main(["detector", "export", "--out", str(path)]) == 0
    return path


@pytest.fixture(scope="session")
def held_out_400() -> DetectorDataset:
    """The 400 held-out frames of `fiasco-sim detector eval` (seed 1), rendered once."""
    from fiasco_sim.perception.detector_training import default_scene_specs, render_dataset

    return render_dataset(default_scene_specs("eval"), 400, 1, progress=False, min_label_pixels=1)


def _one_line_error(capsys: pytest.CaptureFixture[str]) -> str:
    err = capsys.readouterr().err.strip()
    assert err.startswith("fiasco-sim: error: ") and "\n" not in err, err
    return err


def test_export_is_a_checked_model_with_the_weights_settings(exported: Path) -> None:
    model = onnx.load(str(exported))
    onnx.checker.check_model(model, full_check=True)
    props = {p.key: p.value for p in model.metadata_props}
    _, _, meta, digest = load_weights(DEFAULT_WEIGHTS)
    assert props["fiasco.weights_sha256"] == digest
    assert float(props["fiasco.score_threshold"]) == meta["score_threshold"]
    assert props["fiasco.box_voting"] == ("true" if meta["box_voting"] else "false")
    assert props["fiasco.preprocess"] == "stretch"
    assert not list(exported.parent.glob("*.data"))  # weights embedded, no external-data file
    det = OnnxDetector(exported)
    assert (det.input_height, det.input_width) == (240, 320)
    assert det.score_threshold == meta["score_threshold"] and det.box_voting is bool(
        meta["box_voting"]
    )
    assert det.iou_threshold == meta["nms_iou"]


def test_export_is_deterministic(
    exported: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    again = tmp_path / "again.onnx"
    assert main(["detector", "export", "--out", str(again)]) == 0
    assert "max |diff|" in capsys.readouterr().out
    assert again.read_bytes() == exported.read_bytes()
    # Nothing that depends on the checkout or the source text (the exporter's stack traces):
    # the same weights give the same file anywhere.
    data = exported.read_bytes()
    assert b"pkg.torch.onnx" not in data and b"stack_trace" not in data
    assert str(Path(__file__).resolve().parents[1]).encode() not in data


def test_threads_follow_the_project_setting(
    exported: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("FIASCO_THREADS", "2")
    det = OnnxDetector(exported)
    assert det.threads == 2 and det.session.get_session_options().intra_op_num_threads == 2
    assert det.session.get_providers() == ["CPUExecutionProvider"]
    assert OnnxDetector(exported, threads=1).session.get_session_options().intra_op_num_threads == 1


def _compare_on(frames_data: DetectorDataset, onnx_path: Path) -> None:
    from fiasco_sim.perception.detector_training import detector_metrics

    grid = GridDetector.load(threads=1)
    det = OnnxDetector(onnx_path, threads=1)
    frames = frames_data.frames
    with torch_threads(1):
        want = [grid.predict_arrays(f)[0] for f in frames]
    got = det.predict_arrays(frames)
    assert sum(len(b) for b, _ in want) > 2 * len(frames)  # the comparison is about real boxes
    for (wb, ws), (gb, gs) in zip(want, got, strict=True):
        assert len(wb) == len(gb)
        np.testing.assert_allclose(gb, wb, rtol=0, atol=BOX_TOL_PX)
        np.testing.assert_allclose(gs, ws, rtol=0, atol=SCORE_TOL)
    with torch_threads(1):
        m_torch = detector_metrics(grid, frames_data)
    m_onnx = detector_metrics(det, frames_data)
    assert m_onnx.keys() == m_torch.keys()
    for group, m in m_torch.items():
        for key in ("n_truth", "n_detections", "true_positives", "false_positives"):
            assert m_onnx[group][key] == m[key], (group, key)
        for key in ("precision", "recall", "ap"):
            assert m_onnx[group][key] == pytest.approx(m[key], abs=1e-9), (group, key)


def test_onnx_boxes_equal_torch_on_held_out_subset(exported: Path) -> None:
    from fiasco_sim.perception.detector_training import default_scene_specs, render_dataset

    specs = default_scene_specs(
        "eval"
    )  # lab/procedural first; store/grocery second to last when present
    data = render_dataset([specs[0], specs[-2]], 24, 1, progress=False, min_label_pixels=1)
    _compare_on(data, exported)


@pytest.mark.slow
def test_onnx_boxes_and_metrics_equal_torch_on_400_held_out_frames(
    exported: Path, held_out_400: DetectorDataset
) -> None:
    assert len(held_out_400) == 400
    _compare_on(held_out_400, exported)


def test_other_frame_sizes_are_resized_as_torch_does(exported: Path) -> None:
    rng = np.random.default_rng(3)
    frame = rng.integers(0, 256, (180, 260, 3), dtype=np.uint8)
    frame[40:120, 60:140] = (200, 40, 40)
    with torch_threads(1):
        want = GridDetector.load(threads=1).predict_arrays(frame, score_threshold=0.05)[0]
    got = OnnxDetector(exported).predict_arrays(frame, score_threshold=0.05)[0]
    assert len(got[0]) == len(want[0]) > 0
    np.testing.assert_allclose(got[0], want[0], atol=BOX_TOL_PX)
    assert got[0][:, 2].max() <= 260 and got[0][:, 3].max() <= 180


def test_task_runs_the_onnx_model(exported: Path) -> None:
    from fiasco_sim.experiment.runner import _detector, resolve

    run = resolve(
        "lab_procedural",
        [
            'protocol.source="camera"',
            'protocol.detector="onnx"',
            f'detector.onnx_path="{exported}"',
        ],
    )
    det = _detector(run)
    assert isinstance(det, OnnxDetector) and det.path == exported
    frame = np.full((240, 320, 3), 90, np.uint8)
    frame[60:180, 100:200] = (30, 160, 60)
    got = [d.box for d in det.detect(frame)]
    want = [d.box for d in GridDetector.load(threads=1).detect(frame)]
    assert len(got) == len(want) > 0
    np.testing.assert_allclose(got, want, rtol=0, atol=BOX_TOL_PX)


def _model(
    path: Path, in_shape: list[int], out_shape: list[int], *, fiasco_version: str | None = None
) -> Path:
    """A tiny valid ONNX model (Reshape of its input) with the given input and output shapes."""
    from onnx import TensorProto, helper, numpy_helper

    shape = numpy_helper.from_array(np.array(out_shape, dtype=np.int64), "shape")
    graph = helper.make_graph(
        [helper.make_node("Reshape", ["images", "shape"], ["output0"])],
        "bad",
        [helper.make_tensor_value_info("images", TensorProto.FLOAT, in_shape)],
        [helper.make_tensor_value_info("output0", TensorProto.FLOAT, out_shape)],
        [shape],
    )
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 18)], ir_version=10)
    if fiasco_version is not None:
        helper.set_model_props(
            model, {"fiasco.format": "fiasco-grid-detector-onnx", "fiasco.version": fiasco_version}
        )
    onnx.checker.check_model(model)
    path.write_bytes(model.SerializeToString())
    return path


def _bad_files(tmp: Path, exported: Path) -> dict[str, tuple[Path, str]]:
    (tmp / "garbage.onnx").write_bytes(b"this is not a protobuf \x00\xff" * 10)
    (tmp / "truncated.onnx").write_bytes(exported.read_bytes()[:5000])
    (tmp / "empty.onnx").write_bytes(b"")
    (tmp / "weights.onnx").write_bytes(DEFAULT_WEIGHTS.read_bytes())
    return {
        "missing": (tmp / "nope.onnx", "not found"),
        "garbage": (tmp / "garbage.onnx", "could not be loaded"),
        "truncated": (tmp / "truncated.onnx", "could not be loaded"),
        "empty": (tmp / "empty.onnx", "could not be loaded"),
        "torch weights": (tmp / "weights.onnx", "could not be loaded"),
        "grey input": (
            _model(tmp / "grey.onnx", [1, 1, 64, 64], [1, 64, 64]),
            r"\(1, 3, H, W\) input",
        ),
        "batch 2": (
            _model(tmp / "batch.onnx", [2, 3, 32, 32], [2, 3, 1024]),
            r"\(1, 3, H, W\) input",
        ),
        "image output": (
            _model(tmp / "image.onnx", [1, 3, 32, 32], [1, 3, 32, 32]),
            r"output \(1, 4\+nc, N\)",
        ),
        "4 rows": (
            _model(tmp / "rows.onnx", [1, 3, 32, 32], [1, 4, 768]),
            r"output \(1, 4\+nc, N\)",
        ),
        "fiasco v99": (
            _model(tmp / "v99.onnx", [1, 3, 32, 32], [1, 6, 512], fiasco_version="99"),
            "re-export",
        ),
    }


BAD = [
    "missing",
    "garbage",
    "truncated",
    "empty",
    "torch weights",
    "grey input",
    "batch 2",
    "image output",
    "4 rows",
    "fiasco v99",
]


@pytest.mark.parametrize("kind", BAD)
def test_bad_model_file_is_one_line_error(kind: str, exported: Path, tmp_path: Path) -> None:
    path, match = _bad_files(tmp_path, exported)[kind]
    with pytest.raises(MissingResourceError, match=match):
        OnnxDetector(path)


@pytest.fixture
def no_work(monkeypatch: pytest.MonkeyPatch) -> None:
    """Rendering frames, loading the backbone or building a scene fails loudly: a bad model
    must be refused first."""
    import fiasco_sim.experiment.features as features
    import fiasco_sim.perception.detector_training as training
    import fiasco_sim.world.scene as scene

    def work(*_args, **_kwargs):
        raise AssertionError("the command started its work before checking the ONNX model")

    monkeypatch.setattr(training, "render_dataset", work)
    monkeypatch.setattr(features, "load_backbone_for", work)
    monkeypatch.setattr(scene, "build_scene", work)


@pytest.mark.parametrize(
    "kind", ["missing", "garbage", "truncated", "grey input", "image output", "fiasco v99"]
)
def test_bad_model_via_cli_exits_2(
    kind: str, exported: Path, tmp_path: Path, no_work: None, capsys: pytest.CaptureFixture[str]
) -> None:
    path, match = _bad_files(tmp_path, exported)[kind]
    assert (
        main(["detector", "eval", "--detector", "onnx", "--onnx", str(path), "--no-progress"]) == 2
    )
    err = _one_line_error(capsys)
    assert str(path) in err
    run = [
        "run",
        "lab_procedural",
        "--quiet",
        "--source",
        "camera",
        "--out",
        str(tmp_path / "out"),
        "--set",
        'protocol.detector="onnx"',
        "--set",
        f'detector.onnx_path="{path}"',
    ]
    assert main(run) == 2
    assert str(path) in _one_line_error(capsys)
    assert not (tmp_path / "out").exists()


def test_onnx_detector_needs_a_path(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert (
        main(
            [
                "run",
                "lab_procedural",
                "--quiet",
                "--source",
                "camera",
                "--out",
                str(tmp_path / "o"),
                "--set",
                'protocol.detector="onnx"',
            ]
        )
        == 2
    )
    assert "detector.onnx_path" in _one_line_error(capsys)
    assert main(["detector", "eval", "--detector", "onnx"]) == 2
    assert "--onnx" in _one_line_error(capsys)
    assert main(["detector", "eval", "--onnx", "x.onnx"]) == 2
    assert "--detector onnx" in _one_line_error(capsys)
    with pytest.raises(FiascoError, match="needs a model file"):
        OnnxDetector()


def test_missing_onnxruntime_names_the_extra(
    exported: Path,
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    monkeypatch.setitem(sys.modules, "onnxruntime", None)  # import fails as if not installed
    assert main(["detector", "eval", "--detector", "onnx", "--onnx", str(exported)]) == 2
    err = _one_line_error(capsys)
    assert "onnxruntime" in err and "fiasco-sim[onnx]" in err
    monkeypatch.setitem(sys.modules, "onnx", None)
    assert main(["detector", "export", "--out", str(tmp_path / "x.onnx")]) == 2
    assert "fiasco-sim[onnx]" in _one_line_error(capsys)
    assert not (tmp_path / "x.onnx").exists()


@pytest.mark.parametrize("out", ["{dir}", "{dir}/grid.pt", "{file}/grid.onnx"])
def test_export_refuses_bad_out_before_work(
    out: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    import fiasco_sim.perception.onnx_export as onnx_export

    def work(*_args, **_kwargs):
        raise AssertionError("export started before checking --out")

    monkeypatch.setattr(onnx_export, "export_grid_onnx", work)
    a_file = tmp_path / "file.txt"
    a_file.write_text("keep me")
    assert main(["detector", "export", "--out", out.format(dir=tmp_path, file=a_file)]) == 2
    assert "--out" in _one_line_error(capsys)
    assert a_file.read_text() == "keep me"


def test_export_refuses_bad_weights(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "bad.pt"
    torch.save({"format": "something else"}, bad)
    assert (
        main(["detector", "export", "--weights", str(bad), "--out", str(tmp_path / "x.onnx")]) == 2
    )
    assert "not a grid detector weights file" in _one_line_error(capsys)
    assert not (tmp_path / "x.onnx").exists()


def test_export_that_does_not_reproduce_torch_is_not_written(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    import fiasco_sim.perception.onnx_export as onnx_export

    monkeypatch.setattr(onnx_export, "MAX_SELF_CHECK_DIFF", -1.0)  # any difference fails the check
    out = tmp_path / "x.onnx"
    assert main(["detector", "export", "--out", str(out)]) == 2
    assert "does not reproduce torch" in _one_line_error(capsys)
    assert list(tmp_path.iterdir()) == []  # nothing written, no temporary file left
