"""The contract checkers (fiasco_sim.checkers) over every registered implementation, and each
checker catching a deliberately broken one."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from fiasco_sim.checkers import (
    TORCH_DEPARTURES,
    ContractError,
    check_detector,
    check_instance_source,
    check_learner,
    check_navigator,
)
from fiasco_sim.errors import FiascoError
from fiasco_sim.experiment.instances import FeatureInstances
from fiasco_sim.learning import (
    LEARNER_CLASSES,
    BatchSVMClassifier,
    CECClassifier,
    FACTClassifier,
    FIAScoClassifier,
    NearestClassMeanClassifier,
    StreamingLDAClassifier,
)
from fiasco_sim.navigation.config import NavigationConfig

# ------------------------------------------------------------------------------------ learners

#: name -> (a small instance, hyper-parameters that must each be rejected, extra sklearn departures)
LEARNER_CASES = {
    "fiasco": (
        FIAScoClassifier(distance_threshold=2.0, random_state=0),
        {"distance_threshold": 0.0, "n_pseudo": 0},
        {},
    ),
    "batch_svm": (BatchSVMClassifier(), {"C": -1.0, "solver": "nonsense"}, {}),
    "ncm": (NearestClassMeanClassifier(), {}, {}),
    "slda": (StreamingLDAClassifier(), {"shrinkage": 0.0, "distance_threshold": -1.0}, {}),
    "cec": (
        CECClassifier(hidden_dim=8, epochs=2, episodes=1, random_state=0),
        {"epochs": 0, "episode_way": 1, "dropout": 1.0},
        TORCH_DEPARTURES,
    ),
    "fact": (
        FACTClassifier(hidden_dim=8, epochs=2, random_state=0),
        {"n_virtual": 0, "eta": 1.5, "balance": -1.0},
        TORCH_DEPARTURES,
    ),
}


def test_every_registered_learner_has_a_case() -> None:
    from fiasco_sim.experiment import config, fscil

    assert set(LEARNER_CASES) == set(LEARNER_CLASSES) == set(fscil.LEARNERS)
    episode_names = {"svm" if n == "batch_svm" else n for n in LEARNER_CLASSES}
    assert set(config.LEARNERS) <= episode_names
    for name, (learner, _, _) in LEARNER_CASES.items():
        assert type(learner) is LEARNER_CLASSES[name]


#: the capabilities (contracts.CAPABILITIES) each learner case declares
LEARNER_CAPABILITIES = {
    "fiasco": ("cluster_space", "decision_function", "margins", "timed_update"),
    "batch_svm": ("training_data", "decision_function", "margins", "timed_update"),
    "ncm": ("class_counts", "decision_function", "timed_update"),
    "slda": ("class_counts", "decision_function", "timed_update"),
    "cec": ("class_counts", "decision_function", "timed_update"),
    "fact": ("class_counts", "decision_function", "timed_update"),
}


@pytest.mark.parametrize("name", sorted(LEARNER_CASES))
def test_learner_keeps_the_contract(name: str) -> None:
    learner, invalid, departures = LEARNER_CASES[name]
    check_learner(
        learner,
        invalid_params=invalid,
        expected_failed_checks=departures,
        capabilities=LEARNER_CAPABILITIES[name],
    )


def test_learners_with_a_distance_threshold_have_a_cluster_space() -> None:
    check_learner(
        StreamingLDAClassifier(distance_threshold=2.0),
        sklearn=False,
        capabilities=("cluster_space", "class_counts"),
    )
    check_learner(
        BatchSVMClassifier(distance_threshold=2.0),
        sklearn=False,
        capabilities=("cluster_space", "training_data"),
    )


class _Miscounting(NearestClassMeanClassifier):
    """Breaks the class-counts capability: counts_ counts one example too many."""

    def partial_fit(self, X: object, y: object, classes: object = None) -> _Miscounting:
        super().partial_fit(X, y, classes)
        self.counts_ = self.counts_ + np.eye(self.counts_.size, dtype=self.counts_.dtype)[0]
        return self


def test_check_learner_catches_broken_capabilities() -> None:
    with pytest.raises(ContractError, match="counts_ .* do not count"):
        check_learner(_Miscounting(), sklearn=False)
    with pytest.raises(ContractError, match="declares the capability cluster_space"):
        check_learner(NearestClassMeanClassifier(), sklearn=False, capabilities=("cluster_space",))
    with pytest.raises(FiascoError, match="unknown learner capability"):
        check_learner(NearestClassMeanClassifier(), sklearn=False, capabilities=("telepathy",))


class _Unseeded(NearestClassMeanClassifier):
    """Breaks determinism: scores get noise from an unseeded generator."""

    def _class_scores(self, X: np.ndarray) -> np.ndarray:
        return super()._class_scores(X) + np.random.default_rng().normal(
            0.0, 50.0, (X.shape[0], self.classes_.size)
        )


class _Forgetful(NearestClassMeanClassifier):
    """Breaks classes_: only the labels of the latest increment are kept."""

    def partial_fit(self, X: object, y: object, classes: object = None) -> _Forgetful:
        super().partial_fit(X, y, classes)
        self.classes_ = np.unique(np.asarray(y))
        return self


class _Lenient(FIAScoClassifier):
    """Breaks the bad-parameter contract: never checks its hyper-parameters."""

    def _check_params(self) -> None:
        pass


@pytest.mark.parametrize(
    "broken, invalid, message",
    [
        (_Unseeded(), {}, "not deterministic|score differently"),
        (_Forgetful(), {}, "classes_ is"),
        (_Lenient(distance_threshold=2.0, random_state=0), {"n_pseudo": 0}, "no error was raised"),
    ],
)
def test_check_learner_catches_broken_learners(broken, invalid, message) -> None:
    with pytest.raises(ContractError, match=f"breaks the learner contract: .*({message})"):
        check_learner(broken, invalid_params=invalid, sklearn=False)


def test_check_learner_names_unexpected_sklearn_failures(monkeypatch) -> None:
    from fiasco_sim import checkers

    monkeypatch.setattr(checkers, "SKLEARN_DEPARTURES", {})  # no declared departures
    with pytest.raises(
        ContractError, match=r"scikit-learn API\) contract: .*check_estimator_sparse_array"
    ):
        check_learner(NearestClassMeanClassifier())


# ------------------------------------------------------------------------------ instance sources


def _feature_source(seed: int = 0, reuse: bool = True) -> FeatureInstances:
    rng = np.random.default_rng(7)
    X = rng.normal(size=(40, 5)).astype(np.float32)
    y = np.repeat([2, 5, 9, 11], 10)
    return FeatureInstances(
        X, y, X[::2] + 1, y[::2], [2, 5, 9, 11], np.random.default_rng(seed), reuse=reuse
    )


@pytest.mark.parametrize("reuse", [True, False])
def test_feature_instances_keep_the_contract(reuse: bool) -> None:
    check_instance_source(_feature_source(reuse=reuse), twin=_feature_source(reuse=reuse))


class _Float64Source(FeatureInstances):
    def examples(self, env: object, container: int, class_id: int, n: int) -> np.ndarray:
        return super().examples(env, container, class_id, n).astype(np.float64)


class _MiscountingSource(FeatureInstances):
    def remaining(self, class_id: int) -> int | None:
        return 10


def test_check_instance_source_catches_broken_sources() -> None:
    with pytest.raises(ContractError, match="instance source contract: examples"):
        check_instance_source(_Float64Source(*_args()))
    with pytest.raises(ContractError, match="remaining went from 10 to 10"):
        check_instance_source(_MiscountingSource(*_args(), reuse=False))
    with pytest.raises(ContractError, match="not deterministic"):
        check_instance_source(_feature_source(seed=0), twin=_feature_source(seed=1))
    with pytest.raises(ContractError, match="missing .*remaining"):
        check_instance_source(object())  # type: ignore[arg-type]


def _args() -> tuple:
    rng = np.random.default_rng(7)
    X = rng.normal(size=(20, 3)).astype(np.float32)
    y = np.repeat([0, 1], 10)
    return X, y, X, y, [0, 1], np.random.default_rng(0)


@pytest.mark.slow
def test_camera_instances_keep_the_contract() -> None:
    """The camera source on a small procedural lab (random backbone weights: the contract is
    about shapes, labels and seeds, not about the features' quality)."""
    from fiasco_sim.experiment.camera import CameraInstances, scene_key
    from fiasco_sim.experiment.environment import SimEnvironment
    from fiasco_sim.experiment.runner import resolve
    from fiasco_sim.perception.backbones import load_backbone
    from fiasco_sim.perception.config import CameraConfig
    from fiasco_sim.seeding import derive_rng
    from fiasco_sim.sim import RobotSim
    from fiasco_sim.world.catalog import resolve_catalog
    from fiasco_sim.world.scene import build_scene

    run = resolve(
        "lab_procedural",
        [
            "world.n_classes=3",
            "world.n_tables=3",
            "sim.timestep=0.02",
            "sim.control_period=0.1",
            "protocol.test_per_class=2",
        ],
    )
    scene = build_scene(run.task.world, catalog=resolve_catalog(run.task.world))
    backbone = load_backbone("mobilenet_v2", allow_random=True)
    sources = []
    sims = []
    try:
        for _ in range(2):
            sim = RobotSim(scene, run.task.sim, seed=0)
            sims.append(sim)
            env = SimEnvironment(sim, scene=scene)
            sources.append(
                (
                    CameraInstances(
                        scene,
                        env,
                        backbone,
                        derive_rng(0, "contract"),
                        scene_key("contract-test", scene, run.task.sim),
                        2,
                    ),
                    env,
                )
            )
        (source, env), (twin, _) = sources
        c = int(source.classes[0])
        container = int(np.flatnonzero(env.container_classes() == c)[0])
        check_instance_source(source, env=env, container=container)
        assert source.remaining(c) is None
        # every view is cut from a render at the [camera] section's size
        sizes = []
        render = env.sim.render_head

        def spy(width=None, height=None, kind="rgb", quality="fast"):
            sizes.append((width, height))
            return render(width, height, kind, quality)

        env.sim.render_head = spy  # type: ignore[method-assign]
        source.camera = CameraConfig(crop_width=160, crop_height=120)
        source.examples(env, container, c, 2)
        assert sizes and set(sizes) == {(160, 120)}
    finally:
        for sim in sims:
            sim.close()


# ---------------------------------------------------------------------------------- detectors


@pytest.mark.parametrize("name", ["oracle", "grid"])
def test_detectors_keep_the_contract(name: str) -> None:
    from fiasco_sim.perception.detectors import make_detector

    check_detector(make_detector(name))


def _tiny_yolo(path) -> None:
    """A 64x64-input ONNX model in the ultralytics layout: two fixed candidates (1, 4+1, 2)."""
    onnx = pytest.importorskip("onnx")
    from onnx import TensorProto, helper, numpy_helper

    out = np.array([[[20, 44], [20, 40], [16, 20], [12, 16], [0.9, 0.6]]], np.float32)
    nodes = [
        helper.make_node(
            "ReduceMean", ["images"], ["m"], keepdims=1
        ),  # (the input reaches the output)
        helper.make_node("Mul", ["m", "zero"], ["z"]),
        helper.make_node("Reshape", ["z", "shape"], ["z3"]),
        helper.make_node("Add", ["const", "z3"], ["output0"]),
    ]
    inits = [
        numpy_helper.from_array(out, "const"),
        numpy_helper.from_array(np.zeros((), np.float32), "zero"),
        numpy_helper.from_array(np.array([1, 1, 1], np.int64), "shape"),
    ]
    graph = helper.make_graph(
        nodes,
        "tiny",
        [helper.make_tensor_value_info("images", TensorProto.FLOAT, [1, 3, 64, 64])],
        [helper.make_tensor_value_info("output0", TensorProto.FLOAT, [1, 5, 2])],
        inits,
    )
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 13)])
    model.ir_version = 8
    onnx.save(model, str(path))


def test_onnx_detector_keeps_the_contract(tmp_path) -> None:
    pytest.importorskip("onnxruntime")
    from fiasco_sim.perception.detectors import make_detector

    _tiny_yolo(tmp_path / "tiny.onnx")
    detector = make_detector("onnx", model=str(tmp_path / "tiny.onnx"))
    assert len(detector.detect(np.zeros((120, 160, 3), np.uint8))) == 2
    check_detector(detector)


def test_every_detector_name_is_checked() -> None:
    from fiasco_sim.perception.detectors import DETECTORS

    # oracle and grid above; onnx on a tiny model (the user supplies the real one)
    assert set(DETECTORS) == {"oracle", "grid", "onnx"}


class _OutOfFrame:
    name = "out_of_frame"

    def detect(self, rgb: np.ndarray, seg: np.ndarray | None = None) -> list:
        from fiasco_sim.perception.detection import Detection, check_rgb

        check_rgb(rgb)
        return [Detection((0.0, 0.0, rgb.shape[1] + 5.0, 10.0), 0.9)]


class _Overconfident(_OutOfFrame):
    name = "overconfident"

    def detect(self, rgb: np.ndarray, seg: np.ndarray | None = None) -> list:
        from fiasco_sim.perception.detection import Detection, check_rgb

        check_rgb(rgb)
        return [Detection((1.0, 1.0, 5.0, 5.0), 1.5)]


class _Careless(_OutOfFrame):
    """Accepts any frame (no check_rgb)."""

    name = "careless"

    def detect(self, rgb: np.ndarray, seg: np.ndarray | None = None) -> list:
        return []


class _Jittery(_OutOfFrame):
    name = "jittery"

    def detect(self, rgb: np.ndarray, seg: np.ndarray | None = None) -> list:
        from fiasco_sim.perception.detection import Detection, check_rgb

        check_rgb(rgb)
        return [Detection((1.0, 1.0, 5.0, 5.0), float(np.random.default_rng().uniform()))]


@pytest.mark.parametrize(
    "broken, message",
    [
        (_OutOfFrame(), "inside the 160x120 frame"),
        (_Overconfident(), r"score 1.5 is not in \[0, 1\]"),
        (_Careless(), "no error was raised"),
        (_Jittery(), "not deterministic"),
    ],
)
def test_check_detector_catches_broken_detectors(broken, message: str) -> None:
    with pytest.raises(ContractError, match=f"breaks the detector contract: .*{message}"):
        check_detector(broken)


# --------------------------------------------------------------------------------- navigators

NAV = dict(planner_time=0.05, use_prior_map=False)


@pytest.mark.parametrize("mode", ["potential_field", "astar", "ompl", "hybrid"])
def test_navigators_keep_the_contract(mode: str) -> None:
    from fiasco_sim.navigation.registry import make_navigator

    cfg = NavigationConfig(mode=mode, **NAV)  # type: ignore[arg-type]
    check_navigator(
        make_navigator(cfg, np.random.default_rng(5)),
        max_linear_speed=cfg.max_linear_speed,
        max_angular_speed=cfg.max_angular_speed,
        twin=make_navigator(cfg, np.random.default_rng(5)),
    )


def test_every_navigation_mode_is_checked() -> None:
    import fiasco_sim.navigation.modes  # noqa: F401  (registers the modes)
    from fiasco_sim.navigation.registry import MODES

    assert set(MODES) == {"potential_field", "astar", "ompl", "hybrid"}


def test_check_navigator_catches_broken_navigators() -> None:
    from fiasco_sim.navigation.registry import make_navigator

    cfg = NavigationConfig(**NAV)  # type: ignore[arg-type]
    nav = make_navigator(cfg, np.random.default_rng(5))
    with pytest.raises(ContractError, match="exceeds the speed limits"):
        check_navigator(
            nav, max_linear_speed=cfg.max_linear_speed / 10, max_angular_speed=cfg.max_angular_speed
        )
    nav, twin = (
        make_navigator(cfg, np.random.default_rng(5)),
        make_navigator(cfg, np.random.default_rng(6)),
    )
    twin.set_ordering = lambda ordering, table=None: {int(c): 1.0 for c in ordering}  # type: ignore[method-assign]
    with pytest.raises(ContractError, match="forces differ|not deterministic"):
        check_navigator(
            nav,
            max_linear_speed=cfg.max_linear_speed,
            max_angular_speed=cfg.max_angular_speed,
            twin=twin,
        )
    # a mode whose command states are plain strings, not the typed CommandState
    nav = make_navigator(cfg, np.random.default_rng(5))
    step = nav.mode.step

    def untyped(obs: Any, target: Any) -> Any:
        cmd = step(obs, target)
        cmd.state = str(cmd.state)
        return cmd

    nav.mode.step = untyped  # type: ignore[method-assign]
    with pytest.raises(ContractError, match="must be a CommandState"):
        check_navigator(
            nav, max_linear_speed=cfg.max_linear_speed, max_angular_speed=cfg.max_angular_speed
        )
