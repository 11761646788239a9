"""A run: resolve a task + overrides into validated settings, build the episode, run it, record it.

``resolve`` validates everything (task file, ``--set`` overrides, strategy and mode names)
before anything is built or written, so bad input is one error and no output. ``run_episode``
builds the scene, the simulation, the instance source, learner, strategy and navigator, runs
the protocol and returns the record; ``execute`` is the sweep's run function.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from fiasco_sim.config import to_dict
from fiasco_sim.errors import ConfigError
from fiasco_sim.experiment.config import LearnerConfig, ProtocolConfig
from fiasco_sim.experiment.record import EpisodeLog, environment_info

DEFAULT_TASK = "store_procedural"

#: CLI flag -> the ``--set`` key it stands for.
FLAG_KEYS = {
    "learner": "learner.learner",
    "acs": "learner.acs",
    "nav": "navigation.mode",
    "source": "protocol.source",
    "seed": "protocol.seed",
}


@dataclass(frozen=True)
class ResolvedRun:
    """A validated run: the task (all sections) and the pieces this package reads."""

    task: Any
    task_name: str
    seed: int
    protocol: ProtocolConfig
    learner: LearnerConfig
    navigation: Any
    overrides: tuple[str, ...]

    def labels(self) -> dict[str, Any]:
        return {"protocol": self.protocol.protocol, "learner": self.learner.learner,
                "acs": self.learner.acs, "nav": self.navigation.mode, "source": self.protocol.source}


def flag_overrides(**flags: Any) -> list[str]:
    """``--learner svm --nav astar`` as ``--set`` overrides (flags that are None are skipped)."""
    out = []
    for name, value in flags.items():
        if value is not None:
            out.append(f"{FLAG_KEYS[name]}={_toml_value(value)}")
    return out


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        return repr(value)
    return '"' + str(value).replace("\\", "\\\\").replace('"', '\\"') + '"'


def _section(task: Any, name: str, cls: type) -> Any:
    value = getattr(task, name, None)
    if value is None and hasattr(task, "sections"):
        value = task.sections.get(name)
    if value is None:
        return cls()
    if not isinstance(value, cls):
        raise ConfigError(f"task section [{name}] is a {type(value).__name__}, expected {cls.__name__}")
    return value


def resolve(task: str | Path | None = None, overrides: Sequence[str] = ()) -> ResolvedRun:
    """Load and validate ``task`` (a name in ``tasks/`` or a path) with ``--set`` overrides."""
    from fiasco_sim.navigation.config import NavigationConfig
    from fiasco_sim.task import load_task

    name = str(task) if task is not None else DEFAULT_TASK
    loaded = load_task(name, list(overrides))
    protocol = _section(loaded, "protocol", ProtocolConfig)
    learner = _section(loaded, "learner", LearnerConfig)
    navigation = _section(loaded, "navigation", NavigationConfig)
    seed = protocol.seed
    task_name = str(getattr(loaded, "name", None) or Path(name).stem)
    return ResolvedRun(loaded, task_name, seed, protocol, learner, navigation, tuple(overrides))


def config_dict(run: ResolvedRun) -> dict[str, Any]:
    """The full resolved config of a run (every section, defaults filled in)."""
    task = run.task
    for attr in ("to_dict", "as_dict"):
        fn = getattr(task, attr, None)
        if callable(fn):
            data = dict(fn())
            break
    else:
        data = to_dict(task) if dataclasses.is_dataclass(task) else {}
    data.setdefault("protocol", to_dict(run.protocol))
    data.setdefault("learner", to_dict(run.learner))
    data.setdefault("navigation", to_dict(run.navigation))
    data["seed"] = run.seed
    data["overrides"] = list(run.overrides)
    return data


_GL_INFO: dict[str, Any] | None = None


def _gl_info() -> dict[str, Any]:
    global _GL_INFO
    if _GL_INFO is None:
        from fiasco_sim.gl import gl_info

        _GL_INFO = gl_info()
    return _GL_INFO


def run_episode(run: ResolvedRun, *, video: str | Path | None = None, progress: bool = False,
                on_progress: Callable[[int, int, EpisodeLog], None] | None = None) -> dict[str, Any]:
    """Build and run the episode of ``run``; returns its record (not yet written)."""
    # torch/torchvision must be loaded before any EGL context exists (the EGL probe of
    # fiasco_sim.gl, a renderer): importing them afterwards segfaults inside triton's import.
    import torchvision  # noqa: F401

    from fiasco_sim.experiment.episode import Episode
    from fiasco_sim.experiment.learners import make_learner, make_ranker
    from fiasco_sim.sim import RobotSim

    start = time.perf_counter()
    catalog = _catalog(run.task)
    instances = _instances(run, catalog, progress)
    from fiasco_sim.experiment.features import dataset_family

    learner = make_learner(run.learner, run.seed, dataset_family(catalog), instances)
    ranker = make_ranker(run.learner, run.seed)
    from fiasco_sim.world.scene import build_scene

    scene = build_scene(run.task.world, catalog=catalog)  # the layout is world.seed's
    sim = RobotSim(scene, run.task.sim, seed=run.seed)
    recorder = None
    try:
        from fiasco_sim.experiment.environment import SimEnvironment

        env = SimEnvironment(sim)
        if hasattr(instances, "bind"):
            instances.bind(env)
        if video is not None:
            from fiasco_sim.experiment.video import VideoRecorder

            recorder = VideoRecorder(video, env, fps=getattr(run.task.sim, "video_fps", 10))
        detector = _detector(run)
        names = {c.fine_id: c.name for c in catalog.classes}
        ep = Episode(seed=run.seed, protocol=run.protocol, learner_config=run.learner,
                     navigation=run.navigation, env=env, instances=instances, learner=learner,
                     ranker=ranker, class_names=names, video=recorder, detector=detector,
                     on_progress=on_progress)
        if run.protocol.protocol == "interval":
            from fiasco_sim.experiment.interval import run_interval

            log = run_interval(ep)
        else:
            from fiasco_sim.experiment.request import run_request

            log = run_request(ep)
        if recorder is not None:
            recorder.close()
            log.extra["video"] = str(video)
            recorder = None
    finally:
        if recorder is not None:
            recorder.abort()
        sim.close()
    return log.to_record(task=run.task_name, seed=run.seed, labels=run.labels(), config=config_dict(run),
                         environment=environment_info(_gl_info()), wall_time_s=time.perf_counter() - start)


def _catalog(task: Any) -> Any:
    from fiasco_sim.world.catalog import resolve_catalog

    return resolve_catalog(task.world)


def _instances(run: ResolvedRun, catalog: Any, progress: bool) -> Any:
    from fiasco_sim.experiment.features import dataset_instances, load_backbone_for
    from fiasco_sim.seeding import derive_rng

    backbone = load_backbone_for(run.learner)
    rng = derive_rng(run.seed, "episode", "instances")
    if run.protocol.source == "dataset":
        return dataset_instances(catalog, run.protocol, backbone, rng, progress=progress)
    from fiasco_sim.experiment.camera import CameraInstances

    return CameraInstances(run, catalog, backbone, rng)


def _detector(run: ResolvedRun) -> Any:
    from fiasco_sim.perception.detection import make_detector

    name = run.protocol.detector if run.protocol.source == "camera" else "oracle"
    return make_detector(name)


def execute(spec: Any, run_dir: Path | None) -> dict[str, Any]:
    """The sweep's run function: a :class:`~fiasco_sim.experiment.sweep.RunSpec` -> record."""
    overrides = [*spec.overrides, *flag_overrides(learner=spec.learner, acs=spec.acs, nav=spec.nav,
                                                  source=spec.source, seed=spec.seed)]
    return run_episode(resolve(spec.task, overrides))


def check_spec(spec: Any) -> None:
    """Validate a sweep spec without running it (the sweep calls this before starting)."""
    overrides = [*spec.overrides, *flag_overrides(learner=spec.learner, acs=spec.acs, nav=spec.nav,
                                                  source=spec.source, seed=spec.seed)]
    resolve(spec.task, overrides)
