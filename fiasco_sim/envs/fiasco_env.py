"""``FiascoEnv``: the interval protocol as a Gymnasium environment (the agent is the navigator).

The environment is the study itself, not a copy of it: a task resolves as for ``fiasco-sim
run`` (:func:`~fiasco_sim.experiment.runner.resolve`), the world, simulation, instance source,
learner and ACS strategy are built by the runner's own functions
(:func:`~fiasco_sim.experiment.runner.build_world`,
:func:`~fiasco_sim.experiment.runner.build_episode`), and the episode is the protocol's
:class:`~fiasco_sim.experiment.interval.IntervalRun`. The one thing replaced is the navigator's
velocity command of each control step: ``step(action)`` holds ``action`` where ``fiasco-sim run``
holds the navigator's command. Spaces, reward and seeding are documented in ``docs/gym.md``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

import fiasco_sim.gl  # noqa: F401  (chooses MUJOCO_GL before MuJoCo is imported)
from fiasco_sim.config import Override, as_overrides
from fiasco_sim.errors import ConfigError, FiascoError

if TYPE_CHECKING:
    from fiasco_sim.experiment.assembly import EpisodeParts
    from fiasco_sim.experiment.environment import SimEnvironment
    from fiasco_sim.experiment.episode import Detections, Episode
    from fiasco_sim.experiment.interval import IntervalRun
    from fiasco_sim.experiment.record import EpisodeLog
    from fiasco_sim.navigation.config import NavigationConfig
    from fiasco_sim.navigation.navigator import NavCommand, Observation
    from fiasco_sim.navigation.prior_map import PriorMap

#: Task overrides in the forms :func:`task_overrides` accepts.
Overrides = str | Sequence[str | Override] | Mapping[str, object] | None
#: An observation of :class:`FiascoEnv` (the keys of :data:`OBS_KEYS`, and ``camera``).
Obs = dict[str, np.ndarray]

try:
    import gymnasium as gym
    from gymnasium import spaces
except ImportError as exc:  # pragma: no cover - gymnasium is a runtime dependency
    raise FiascoError("fiasco_sim.envs needs gymnasium (pip install 'gymnasium>=1.2,<2')") from exc

#: A finite bound for odometry coordinates (m) and unwrapped yaw (rad) in the observation space.
COORD_BOUND = 1.0e6
#: The observation's keys (besides the optional ``camera``).
OBS_KEYS = ("pose", "scan", "observed", "container_xy", "desire", "clock")


def task_overrides(overrides: Overrides = None, **dotted: object) -> list[Override]:
    """Task overrides in every accepted form as :class:`~fiasco_sim.config.Override` objects.

    ``overrides`` is a sequence of ``"section.key=value"`` strings (as ``fiasco-sim run --set``)
    or :class:`~fiasco_sim.config.Override` objects, or a nested mapping
    ``{"protocol": {"n_intervals": 2}}`` (or a flat ``{"protocol.n_intervals": 2}``); keyword
    arguments are ``section.key`` (``**{"protocol.n_intervals": 2}``) or ``section__key``
    (``protocol__n_intervals=2``). Values from mappings and keywords are kept as values."""
    out: list[Override] = []
    if overrides is None:
        pass
    elif isinstance(overrides, str):
        out.append(Override.parse(overrides))
    elif isinstance(overrides, Mapping):
        out += [Override.of(key, value) for key, value in _flatten(overrides)]
    elif isinstance(overrides, Sequence):
        out += as_overrides(overrides)
    else:
        raise ConfigError(
            "overrides must be 'section.key=value' strings or a mapping, got "
            f"{type(overrides).__name__}"
        )
    for key, value in dotted.items():
        name = key.replace("__", ".")
        if "." not in name:
            raise ConfigError(
                f"unknown FiascoEnv argument {key!r}: task overrides are 'section.key' "
                f"(**{{'protocol.n_intervals': 2}}) or section__key (protocol__n_intervals=2)"
            )
        out.append(Override.of(name, value))
    return out


def override_strings(overrides: Overrides = None, **dotted: object) -> list[str]:
    """The overrides of :func:`task_overrides` as ``--set`` strings ``section.key=value`` (what
    a record keeps under ``config.overrides``)."""
    return [o.text for o in task_overrides(overrides, **dotted)]


def _flatten(data: Mapping[str, object], prefix: str = "") -> list[tuple[str, object]]:
    items: list[tuple[str, object]] = []
    for key, value in data.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            items += _flatten(value, name + ".")
        else:
            items.append((name, value))
    return items


class AgentNavigator:
    """Stands in for the episode's navigator when the agent drives: it keeps the ACS forces the
    protocol sets at each re-ranking (the same quartile table as the potential field), so the
    observation and the reward can read them, and never commands anything."""

    def __init__(self, config: NavigationConfig) -> None:
        self.config = config
        self.forces: dict[int, float] = {}
        self.counters: dict[str, int] = {}
        self.time_in_state: dict[str, float] = {}

    def reset(self, pose: ArrayLike, time: float = 0.0) -> None:
        """Nothing to reset (the agent keeps its own state)."""

    def set_ordering(
        self, ordering: Sequence[int] | np.ndarray, table: str | None = None
    ) -> dict[int, float]:
        from fiasco_sim.navigation.potential_field import quartile_forces

        self.forces = quartile_forces(ordering, table or self.config.force_table)
        return dict(self.forces)

    def step(
        self, obs: Observation, target: tuple[int | None, ArrayLike] | None = None
    ) -> NavCommand:
        """Never called: the agent's action drives the robot (the environment calls
        ``IntervalRun.advance`` with it), so there is no navigator command."""
        raise FiascoError("AgentNavigator never commands: the agent's action drives the robot")

    def force_of(self, classes: np.ndarray) -> np.ndarray:
        """Force value of each class id (0 for a class without one)."""
        return np.array(
            [self.forces.get(int(c), 0.0) for c in np.asarray(classes).ravel()], dtype=np.float64
        )


class _LiveFrames:
    """The video's frame composer for ``render()``: tracks the episode, writes nothing."""

    def __init__(self, env: SimEnvironment) -> None:
        from fiasco_sim.experiment.video import FrameComposer

        self.composer = FrameComposer(env)

    def note_collection(
        self, container: int, class_id: int, n: int, predicted: int | None = None
    ) -> None:
        self.composer.note_collection(container, class_id, n, predicted)

    def new_interval(self) -> None:
        self.composer.new_interval()

    def maybe_frame(
        self,
        ep: Episode,
        log: EpisodeLog,
        ordering: np.ndarray,
        diag: NavCommand | None = None,
        force: bool = False,
        detections: Detections | None = None,
    ) -> None:
        self.composer.track(diag)

    def abort(self) -> None:
        """Nothing to discard (no file is written)."""


#: ``action_scale`` choices: ``normalized`` (Box [-1, 1]^3, scaled by the speed limits in the
#: env) or ``physical`` (Box in m/s and rad/s: the navigator's commands as they are).
ACTION_SCALES = ("normalized", "physical")


# gymnasium types its Dict space as Space[dict[str, Space]], so the env's ObsType is left open
class FiascoEnv(gym.Env[dict[str, Any], np.ndarray]):
    """One episode of the interval protocol of a task, driven by the agent's base velocity.

    ``task``: a task name in ``tasks/`` or a path; task overrides as in :func:`task_overrides`
    (``overrides=`` or ``section.key`` / ``section__key`` keywords). ``camera_size=(w, h)`` adds
    the head camera's RGB image to the observation (``None``: no image). ``render_mode``:
    ``None`` or ``"rgb_array"`` (the episode video's frame). ``action_scale``: ``normalized``
    (the default: actions in [-1, 1], times ``[sim] max_linear_speed, max_linear_speed,
    max_angular_speed`` in the env) or ``physical`` (actions in m/s and rad/s, e.g. a
    navigator's commands, passed on unchanged). Details: ``docs/gym.md``.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(
        self,
        task: str = "store_procedural",
        *,
        overrides: Overrides = None,
        camera_size: tuple[int, int] | None = None,
        render_mode: str | None = None,
        action_scale: str = "normalized",
        **overrides_by_key: object,
    ) -> None:
        from fiasco_sim.experiment.runner import build_world, resolve
        from fiasco_sim.sim import RobotSim

        if render_mode not in (None, "rgb_array"):
            raise ConfigError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        if action_scale not in ACTION_SCALES:
            raise ConfigError(
                f"action_scale must be 'normalized' or 'physical', got {action_scale!r}"
            )
        self.action_scale = action_scale
        self.render_mode = render_mode
        self.camera_size = _camera_size(camera_size)
        self.run = resolve(task, task_overrides(overrides, **overrides_by_key))
        if self.run.protocol.protocol != "interval":
            raise ConfigError(
                f"protocol.protocol: the Gymnasium environment runs the interval protocol, "
                f"got {self.run.protocol.protocol!r}"
            )
        self.world = build_world(self.run)
        self.sim = RobotSim(self.world.scene, self.run.task.sim, seed=self.run.seed)
        from fiasco_sim.experiment.environment import SimEnvironment

        probe = SimEnvironment(self.sim, scene=self.world.scene)
        self.container_names: list[str] = list(probe.container_names)
        self.container_classes = probe.container_classes()
        self.n_containers = len(self.container_names)
        _, self.scan_angles = self.sim.range_scan()
        self._frames: _LiveFrames | None = (
            _LiveFrames(probe) if render_mode == "rgb_array" else None
        )
        self.action_space, self.observation_space = self._spaces()
        self.episode_seed: int | None = None
        self.interval_run: IntervalRun | None = None
        self.parts: EpisodeParts | None = None
        self._agent_nav: AgentNavigator | None = None

    # ----------------------------------------------------------------- spaces
    def _spaces(self) -> tuple[spaces.Box, spaces.Dict]:
        sim_cfg, proto = self.run.task.sim, self.run.protocol
        v, w = float(sim_cfg.max_linear_speed), float(sim_cfg.max_angular_speed)
        #: what one unit of the action is in m/s, m/s, rad/s (the speed limits when normalized)
        self.action_units = np.array(
            [v, v, w] if self.action_scale == "normalized" else [1.0, 1.0, 1.0]
        )
        bound = np.ones(3) if self.action_scale == "normalized" else np.array([v, v, w])
        action = spaces.Box(-bound.astype(np.float32), bound.astype(np.float32), dtype=np.float32)
        from fiasco_sim.navigation.potential_field import force_table

        table = force_table(self.run.navigation.force_table)
        lo_f, hi_f = min(min(table), 0.0), max(max(table), 0.0)
        n = self.n_containers
        obs: dict[str, spaces.Space[np.ndarray]] = {
            "pose": spaces.Box(-COORD_BOUND, COORD_BOUND, (3,), np.float64),
            "scan": spaces.Box(0.0, float(sim_cfg.range_max), (len(self.scan_angles),), np.float64),
            "observed": spaces.MultiBinary(n),
            "container_xy": spaces.Box(-COORD_BOUND, COORD_BOUND, (n, 2), np.float64),
            "desire": spaces.Box(lo_f, hi_f, (n,), np.float64),
            "clock": spaces.Box(
                np.zeros(2),
                np.array([float(proto.n_intervals), float(proto.interval_s)]),
                (2,),
                np.float64,
            ),
        }
        if self.camera_size is not None:
            w_px, h_px = self.camera_size
            obs["camera"] = spaces.Box(0, 255, (h_px, w_px, 3), np.uint8)
        return action, spaces.Dict(obs)

    @property
    def navigation_config(self) -> NavigationConfig:
        """The task's ``[navigation]`` settings (``d_far``, ``d_close``, the force table, ...)."""
        return self.run.navigation

    @property
    def force_scale(self) -> float:
        """The reward's scale F: the largest |force| of the task's force table."""
        from fiasco_sim.navigation.potential_field import force_table

        return float(max(abs(v) for v in force_table(self.run.navigation.force_table)))

    def prior_map(self) -> PriorMap:
        """The scene's walls and furniture as a navigation ``PriorMap`` (what the study's navigator
        gets)."""
        from fiasco_sim.navigation.prior_map import PriorMap

        scene = self.world.scene
        return PriorMap(list(scene.walls) + list(scene.furniture), bounds=scene.bounds)

    @property
    def log(self) -> EpisodeLog | None:
        """The episode's :class:`~fiasco_sim.experiment.record.EpisodeLog` (curve, examples per
        class)."""
        return None if self.interval_run is None else self.interval_run.log

    # ----------------------------------------------------------------- gym API
    def reset(
        self, *, seed: int | None = None, options: dict[str, object] | None = None
    ) -> tuple[Obs, dict[str, object]]:
        """Start an episode. ``seed`` is the run seed (as ``fiasco-sim run --seed``); without one
        the first episode uses the task's ``protocol.seed`` and later ones draw theirs from
        ``np_random``. Every stream of the episode derives from it (docs/gym.md)."""
        from fiasco_sim.experiment.interval import IntervalRun
        from fiasco_sim.experiment.runner import build_episode

        if seed is None and self._np_random is None:
            seed = self.run.seed
        if seed is not None and (
            isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0
        ):
            raise FiascoError(f"seed must be a non-negative integer, got {seed!r}")
        super().reset(seed=None if seed is None else int(seed))
        episode_seed = int(seed) if seed is not None else int(self.np_random.integers(2**31 - 1))
        run = dataclasses.replace(
            self.run,
            seed=episode_seed,
            protocol=dataclasses.replace(self.run.protocol, seed=episode_seed),
        )
        self.episode_seed = episode_seed
        self._episode_run = run
        self.sim.reset(seed=episode_seed)
        self._agent_nav = AgentNavigator(run.navigation)
        frames = self._frames
        if frames is not None:
            frames.composer.clear()
        self.parts = build_episode(
            run,
            self.world,
            self.sim,
            navigator=self._agent_nav,
            video=(lambda env: frames) if frames is not None else None,
        )
        if frames is not None:
            frames.composer.env = self.parts.ep.env
        self.interval_run = IntervalRun(self.parts.ep)
        self.interval_run.begin()
        self._view = self.interval_run.observe()
        info = self._info(0, 0)
        info["interval_ended"] = False
        return self._observation(), info

    def step(self, action: ArrayLike) -> tuple[Obs, float, bool, bool, dict[str, object]]:
        """Hold ``action`` = (vx, vy, wz) (robot frame; clipped to the action space, then times
        :attr:`action_units` (the speed limits when normalized) in m/s and rad/s, then clipped by
        the robot to its speed limits) for one control step."""
        run = self.interval_run
        if run is None:
            raise FiascoError("call reset() before step()")
        if run.done:
            raise FiascoError("the episode is over (its last interval ended): call reset()")
        a = np.asarray(action, dtype=np.float64).reshape(-1)
        if a.shape != (3,) or not np.isfinite(a).all():
            raise FiascoError(f"action must be 3 finite numbers (vx, vy, wz), got {action!r}")
        box = self.action_space
        assert isinstance(box, spaces.Box)
        a = np.clip(a, box.low.astype(np.float64), box.high.astype(np.float64))
        if self.action_scale == "normalized":
            a = a * self.action_units
        assert self._agent_nav is not None
        weights = dict(self._agent_nav.forces)  # the ordering the collections happen under
        outcome = run.advance((float(a[0]), float(a[1]), float(a[2])))
        scale = self.force_scale
        reward = float(
            sum(c.n * -weights.get(c.class_id, 0.0) / scale for c in outcome.collections)
        )
        terminated = run.done
        if terminated:  # the log gets what the protocol and the runner add at the end
            from fiasco_sim.experiment.runner import finish_log

            assert self.parts is not None
            finish_log(self._episode_run, self.world, self.parts, run.end())
        self._view = run.observe()
        info = self._info(len(outcome.collections), sum(c.n for c in outcome.collections))
        info["interval_ended"] = outcome.interval_ended
        return self._observation(), reward, terminated, False, info

    def render(self) -> np.ndarray | None:
        """``rgb_array``: the episode video's frame (head view beside the top-down map)."""
        if self.render_mode is None:
            return None
        if self.interval_run is None:
            raise FiascoError("call reset() before render()")
        assert self._frames is not None
        run = self.interval_run
        return self._frames.composer.compose(run.ep, run.log, run.ordering)

    def close(self) -> None:
        # close() may run on an env whose __init__ failed before the simulation existed
        sim = getattr(self, "sim", None)
        if sim is not None:
            sim.close()
            self.sim = None

    # ----------------------------------------------------------------- helpers
    def _observation(self) -> Obs:
        view, run = self._view, self.interval_run
        assert self._agent_nav is not None and run is not None
        n = self.n_containers
        observed = np.zeros(n, dtype=np.int8)
        xy = np.zeros((n, 2), dtype=np.float64)
        desire = np.zeros(n, dtype=np.float64)
        observed[view.visible] = 1
        xy[view.visible] = view.positions
        desire[view.visible] = self._agent_nav.force_of(view.classes)
        interval = min(run.interval, run.n_intervals)
        left = (
            0.0
            if run.done
            else max(0.0, min(run.t_end - view.time, float(run.ep.protocol.interval_s)))
        )
        obs: Obs = {
            "pose": np.array(view.pose, dtype=np.float64),
            "scan": np.array(view.scan[0], dtype=np.float64),
            "observed": observed,
            "container_xy": xy,
            "desire": desire,
            "clock": np.array([float(interval), left], dtype=np.float64),
        }
        if self.camera_size is not None:
            obs["camera"] = np.ascontiguousarray(
                self.sim.render_head(*self.camera_size, kind="rgb")
            ).copy()
        return obs

    def _info(self, collections: int, examples: int) -> dict[str, object]:
        run = self.interval_run
        assert run is not None
        log = run.log
        return {
            "time": float(self._view.time),
            "interval": int(run.interval),
            "accuracy": float(run.ep.last_accuracy),
            "collections": int(collections),
            "examples": int(examples),
            "classes_collected": len({int(run.classes[c]) for c in run.visited}),
            "examples_total": int(sum(log.examples_per_class.values())),
            "episode_seed": int(self.episode_seed if self.episode_seed is not None else -1),
        }


def _camera_size(size: tuple[int, int] | None) -> tuple[int, int] | None:
    if size is None:
        return None
    try:
        w, h = (int(v) for v in size)
    except (TypeError, ValueError):
        raise ConfigError(f"camera_size must be (width, height) or None, got {size!r}") from None
    if not (8 <= w <= 4096 and 8 <= h <= 4096):
        raise ConfigError(
            f"camera_size: width and height must be between 8 and 4096 pixels, got {size!r}"
        )
    return w, h
