"""A run: resolve a task + overrides into validated settings, build the episode, run it, record it.

``resolve`` validates everything (task file, ``--set`` overrides, strategy and mode names)
before anything is built or written, so bad input is one error and no output. ``run_episode``
builds the scene, the simulation, the instance source, learner, strategy and navigator, runs
the protocol and returns the record; ``execute`` is the sweep's run function.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, TypeVar

from fiasco_sim.config import Override, as_overrides
from fiasco_sim.errors import ConfigError, MissingResourceError
from fiasco_sim.experiment.assembly import (
    EpisodeParts,
    EpisodeWorld,
    ResolvedRun,
    SourceInputs,
    protocol_entry,
    source_entry,
)
from fiasco_sim.experiment.config import LearnerConfig, ProtocolConfig
from fiasco_sim.experiment.record import EpisodeLog, JsonObject, Record, environment_info
from fiasco_sim.storage import as_plain_json

if TYPE_CHECKING:
    from fiasco_sim.contracts import Detector, Learner, Navigator
    from fiasco_sim.experiment.environment import SimEnvironment
    from fiasco_sim.experiment.episode import FrameSink
    from fiasco_sim.experiment.sweep import RunSpec
    from fiasco_sim.experiment.task import Task
    from fiasco_sim.experiment.video import VideoRecorder
    from fiasco_sim.perception.config import DetectorConfig
    from fiasco_sim.perception.frozen import Runtime
    from fiasco_sim.sim import RobotSim

S = TypeVar("S")

DEFAULT_TASK = "store_procedural"

#: CLI flag -> the ``--set`` key it stands for.
FLAG_KEYS = {
    "learner": "learner.learner",
    "acs": "learner.acs",
    "nav": "navigation.mode",
    "source": "protocol.source",
    "seed": "protocol.seed",
}


def flag_overrides(**flags: object) -> list[Override]:
    """``--learner svm --nav astar`` as overrides of the keys they stand for (``FLAG_KEYS``;
    flags that are None are skipped)."""
    return [
        Override.of(FLAG_KEYS[name], value) for name, value in flags.items() if value is not None
    ]


def _section(task: Task, name: str, cls: type[S]) -> S:
    """Section ``name`` of a validated task, checked to be a ``cls``."""
    value = task.section(name)
    if not isinstance(value, cls):
        raise ConfigError(
            f"task section [{name}] is a {type(value).__name__}, expected {cls.__name__}"
        )
    return value


def resolve(
    task: str | Path | None = None, overrides: Sequence[str | Override] = ()
) -> ResolvedRun:
    """Load and validate ``task`` (a name in ``tasks/`` or a path) with overrides
    (:class:`~fiasco_sim.config.Override`, or ``--set`` strings, parsed here)."""
    from fiasco_sim.experiment.task import load_task
    from fiasco_sim.navigation.config import NavigationConfig

    name = str(task) if task is not None else DEFAULT_TASK
    parsed = as_overrides(overrides)
    loaded = load_task(name, parsed)
    protocol = _section(loaded, "protocol", ProtocolConfig)
    learner = _section(loaded, "learner", LearnerConfig)
    navigation = _section(loaded, "navigation", NavigationConfig)
    seed = protocol.seed
    _check_detector(protocol, loaded.detector)
    task_name = loaded.name or Path(name).stem
    return ResolvedRun(loaded, task_name, seed, protocol, learner, navigation, parsed)


def config_dict(run: ResolvedRun) -> JsonObject:
    """The full resolved config of a run (every section, defaults filled in)."""
    data = run.task.to_dict()  # name, description and every section (all sections are always set)
    data["seed"] = run.seed
    data["overrides"] = [o.text for o in run.overrides]
    return data


_GL_INFO: JsonObject | None = None


def _gl_info() -> JsonObject:
    global _GL_INFO
    if _GL_INFO is None:
        from fiasco_sim.gl import gl_info

        _GL_INFO = dict[str, object](gl_info())
    return _GL_INFO


def build_world(run: ResolvedRun) -> EpisodeWorld:
    """The catalog, backbone and scene of ``run`` (the layout is ``world.seed``'s, not the
    run's)."""
    from fiasco_sim.experiment.features import dataset_family, load_backbone_for
    from fiasco_sim.world.catalog import resolve_catalog
    from fiasco_sim.world.scene import build_scene

    catalog = resolve_catalog(run.task.world)
    backbone = load_backbone_for(run.learner, _inference(run))
    scene = build_scene(run.task.world, catalog=catalog)
    return EpisodeWorld(catalog, backbone, dataset_family(catalog), scene)


def build_episode(
    run: ResolvedRun,
    world: EpisodeWorld,
    sim: RobotSim,
    *,
    video: Callable[[SimEnvironment], FrameSink] | None = None,
    progress: bool = False,
    on_progress: Callable[[int, int, EpisodeLog], None] | None = None,
    navigator: Navigator | None = None,
    detector: Detector | None = None,
) -> EpisodeParts:
    """The :class:`~fiasco_sim.experiment.episode.Episode` of ``run`` on ``sim`` (a ``RobotSim``
    of ``world.scene`` seeded with ``run.seed``): instance source (the registered
    ``protocol.source``), learner, ACS strategy and navigator (``navigator``: one to use instead
    of the configured one), all from ``run.seed``; ``detector``: one already built (default:
    the run's, built here). ``video`` is a factory ``env -> recorder`` (a
    :class:`~fiasco_sim.experiment.video.VideoRecorder` or any other
    :class:`~fiasco_sim.experiment.episode.FrameSink`)."""
    from fiasco_sim.experiment.environment import SimEnvironment
    from fiasco_sim.experiment.episode import Episode
    from fiasco_sim.experiment.features import dataset_instances
    from fiasco_sim.experiment.learners import calibrates_on_pool, make_learner, make_ranker
    from fiasco_sim.seeding import derive_rng

    source = source_entry(run.protocol.source)
    rng = derive_rng(run.seed, "episode", "instances")
    pool = None
    if source.uses_pool or calibrates_on_pool(run.learner):
        # the dataset source, or (camera mode) the photos of the scene's classes to calibrate D on
        pool = dataset_instances(
            world.catalog, run.protocol, world.backbone, rng, progress=progress
        )
    env = SimEnvironment(sim, scene=world.scene)
    instances = source.factory(SourceInputs(run, world, env, rng, progress, pool))
    learner = make_learner(run.learner, run.seed, world.family, pool)
    ranker = make_ranker(run.learner, run.seed)
    recorder = video(env) if video is not None else None
    names = {c.fine_id: c.name for c in world.catalog.classes}
    try:
        ep = Episode(
            seed=run.seed,
            protocol=run.protocol,
            learner_config=run.learner,
            navigation=run.navigation,
            env=env,
            instances=instances,
            learner=learner,
            ranker=ranker,
            class_names=names,
            video=recorder,
            detector=detector if detector is not None else _detector(run),
            on_progress=on_progress,
            navigator=navigator,  # type: ignore[arg-type]  # None: Episode makes the configured one
        )
    except BaseException:
        if recorder is not None:
            recorder.abort()
        raise
    return EpisodeParts(ep, instances, pool)


def finish_log(run: ResolvedRun, world: EpisodeWorld, parts: EpisodeParts, log: EpisodeLog) -> None:
    """Add what the record keeps beside the protocol's own log (D, test size, clusters,
    backbone)."""
    import numpy as np

    from fiasco_sim.contracts import HasExtraTestSets
    from fiasco_sim.experiment.learners import distance_threshold, records_distance_threshold

    if records_distance_threshold(run.learner):
        log.extra["distance_threshold"], log.extra["distance_threshold_source"] = (
            distance_threshold(run.learner, world.family, parts.pool)
        )
    log.extra["n_test"] = int(len(parts.instances.test_y))
    if isinstance(parts.instances, HasExtraTestSets):  # name the curves; summarise the extra ones
        log.extra["curve_name"] = parts.instances.test_set_name
        log.extra["test_curves"] = {
            name: {
                "n_test": int(y.size),
                **curve,
                "average_incremental_accuracy": float(np.mean(curve["accuracy"])),
                "final_accuracy": float(curve["accuracy"][-1]),
            }
            for name, (_, y) in parts.instances.extra_tests.items()
            if (curve := parts.ep.test_curves.get(name))
        }
    log.extra["split"] = run.protocol.split
    log.extra.update(cluster_summary(parts.ep.learner))
    log.extra["backbone"] = world.backbone.name


def run_episode(
    run: ResolvedRun,
    *,
    video: str | Path | None = None,
    progress: bool = False,
    on_progress: Callable[[int, int, EpisodeLog], None] | None = None,
    on_start: Callable[[], None] | None = None,
) -> Record:
    """Build and run the episode of ``run``; returns its record (not yet written).

    ``progress``: show the setup's own bars (feature bank, test views). ``on_start`` is called
    once the episode is built (scene, simulation, instance source with its feature bank or test
    set, learner), right before the protocol runs, so that an episode progress bar started there
    times the episode alone; ``on_progress(done, total, log)`` then follows each interval or
    request."""
    from fiasco_sim.sim import RobotSim

    start = time.perf_counter()
    detector = _detector(run)  # first: a bad model file fails before the scene is built
    world = build_world(run)
    sim = RobotSim(world.scene, run.task.sim, seed=run.seed)
    recorder: VideoRecorder | None = None
    try:
        # the recorder build_episode makes (it aborts it if it fails)
        made: list[VideoRecorder] = []
        make_video = None
        if video is not None:
            from fiasco_sim.experiment.video import VideoRecorder

            def make_video(env: SimEnvironment) -> VideoRecorder:
                made.append(VideoRecorder(video, env, fps=run.task.sim.video_fps))
                return made[-1]

        parts = build_episode(
            run,
            world,
            sim,
            video=make_video,
            progress=progress,
            on_progress=on_progress,
            detector=detector,
        )
        recorder = made[0] if made else None
        setup_s = time.perf_counter() - start
        if on_start is not None:
            on_start()
        log = protocol_entry(run.protocol.protocol).run(parts.ep)
        finish_log(run, world, parts, log)
        if recorder is not None:
            recorder.close()
            log.extra["video"] = str(video)
            log.extra["video_frames"] = recorder.n_frames
            recorder = None
    finally:
        if recorder is not None:
            recorder.abort()
        sim.close()
    record = log.to_record(
        task=run.task_name,
        seed=run.seed,
        labels=run.labels(),
        config=config_dict(run),
        environment=environment_info(_gl_info()),
        wall_time_s=time.perf_counter() - start,
    )
    record["timings"]["setup_s"] = setup_s
    record["timings"]["episode_s"] = record["timings"]["wall_time_s"] - setup_s
    return record


def cluster_summary(learner: Learner) -> dict[str, float]:
    """Mean cluster weight, singleton share and cluster count of a learner's cluster space (if
    any)."""
    from fiasco_sim.contracts import HasClusterSpace

    if not isinstance(learner, HasClusterSpace) or learner.cluster_space_.n_clusters == 0:
        return {}
    space = learner.cluster_space_
    import numpy as np

    weights = np.concatenate([space.clusters_of(c)[1] for c in space.classes])
    return {
        "n_clusters": int(weights.size),
        "mean_cluster_weight": float(weights.mean()),
        "singleton_fraction": float(np.mean(weights == 1)),
    }


def _check_detector(protocol: ProtocolConfig, detector: DetectorConfig) -> None:
    """The onnx detector (a source that uses ``protocol.detector``: camera mode) needs
    ``detector.onnx_path``, naming a file that exists."""
    if not source_entry(protocol.source).uses_detector or protocol.detector != "onnx":
        return
    path = detector.onnx_path
    if path is None:
        raise ConfigError(
            'detector.onnx_path: protocol.detector = "onnx" needs a model file '
            "(write one with `fiasco-sim detector export --out FILE.onnx`)"
        )
    if not Path(path).is_file():
        raise MissingResourceError(f"detector.onnx_path: ONNX model not found: {path}")


def _inference(run: ResolvedRun) -> Runtime:
    """How the run's torch nets run: ``camera.inference`` for a source that renders what the
    backbone describes (camera mode), else eager (the dataset source's features come from the
    feature bank, extracted once and cached, as they always were)."""
    return run.task.camera.inference if source_entry(run.protocol.source).uses_detector else "eager"


def _detector(run: ResolvedRun) -> Detector:
    from fiasco_sim.perception.detectors import make_detector

    name = run.protocol.detector if source_entry(run.protocol.source).uses_detector else "oracle"
    if name == "onnx":
        return make_detector(name, model=run.task.detector.onnx_path)
    if name == "grid":
        return make_detector(name, runtime=_inference(run))
    return make_detector(name)


def execute(spec: RunSpec, run_dir: Path | None) -> Record:
    """The sweep's run function: a :class:`~fiasco_sim.experiment.sweep.RunSpec` -> record."""
    return run_episode(resolve(spec.task, _spec_overrides(spec)))


def check_spec(spec: RunSpec) -> None:
    """Validate a sweep spec without running it (the sweep calls this before starting)."""
    resolve(spec.task, _spec_overrides(spec))


def current_config(spec: RunSpec) -> JsonObject:
    """The config ``spec`` resolves to with this code, as its record stores it (the sweep's
    resume compares it, so a record made before a default changed is rerun, not reused)."""
    return as_plain_json(config_dict(resolve(spec.task, _spec_overrides(spec))))


def _spec_overrides(spec: RunSpec) -> list[Override]:
    """A sweep spec's overrides: its ``--set`` strings (kept as text in the sweep file, parsed
    here) and its labels as overrides of their keys."""
    return [
        *as_overrides(spec.overrides),
        *flag_overrides(
            learner=spec.learner, acs=spec.acs, nav=spec.nav, source=spec.source, seed=spec.seed
        ),
    ]
