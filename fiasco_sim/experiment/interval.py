"""The interval protocol (the paper's simulation): explore, collect, update, evaluate, re-rank.

Each interval the robot explores for ``protocol.interval_s`` seconds of simulated time with
the navigator (forces from the current ACS ordering). Containers within ``d_far`` of the
robot and not hidden behind a wall (``protocol.line_of_sight``) are what it observes; a
non-empty container within ``d_close`` of the robot's *true* position is collected (its whole
stock of 5–9 examples, then it is empty until the next interval's restock; the camera source may
see fewer of them; with ``protocol.stock_split = "by_items"`` the class patches of one cluttered
scene container share its count, :mod:`~fiasco_sim.experiment.stock`). The published protocol's
choices (``protocol.stock``, ``spare_containers``, ``reuse_photos``): stocks drawn once per seed
and restocked to them; spare containers never stocked; a class whose photos are used up no longer
offered (its containers count as empty). After the interval the learner is updated with the
examples collected, evaluated on the fixed test set of all scene classes, and the classes are
re-ranked for the navigator.

:class:`IntervalRun` is the protocol as a steppable object: :meth:`~IntervalRun.begin`, then
per control step :meth:`~IntervalRun.observe` (what the navigator sees) and
:meth:`~IntervalRun.advance` (hold a velocity command for one control step, collect, and at
an interval's end update, evaluate and re-rank), then :meth:`~IntervalRun.end`. With
``protocol.perception = "detected"`` what the navigator observes is the belief of a
:class:`~fiasco_sim.experiment.perceived.PerceivedField` instead (the head camera looks at a
fixed rate inside :meth:`~IntervalRun.observe`; collections tell it what the robot emptied).
:func:`run_interval` drives it with the episode's navigator; the Gymnasium environment
(:mod:`fiasco_sim.envs`) drives it with the agent's action in place of the navigator's command.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from fiasco_sim.errors import FiascoError
from fiasco_sim.experiment.assembly import register_protocol
from fiasco_sim.experiment.episode import Episode
from fiasco_sim.experiment.record import EpisodeLog
from fiasco_sim.experiment.stock import split_by_items

if TYPE_CHECKING:
    from fiasco_sim.experiment.perceived import PerceivedField
    from fiasco_sim.navigation.navigator import NavCommand


@dataclass
class ControlView:
    """What the robot senses at one control step (the navigator's input).

    ``visible`` are the observed containers' indices (ascending), ``positions`` their (x, y)
    in the odometry frame, ``classes`` their fine class ids (with ``protocol.perception =
    "detected"``: the believed ones, :mod:`~fiasco_sim.experiment.perceived`); ``pose`` is the
    odometry pose and ``scan`` the range scan ``(distances, angles)``."""

    time: float
    pose: np.ndarray
    scan: tuple[np.ndarray, np.ndarray]
    visible: np.ndarray
    positions: np.ndarray
    classes: np.ndarray


@dataclass
class Collection:
    """One container collected during a control step: ``n`` examples of ``class_id``."""

    container: int
    class_id: int
    n: int


@dataclass
class StepOutcome:
    """What one :meth:`IntervalRun.advance` did: distance moved, collections, and whether an
    interval ended in it (then ``accuracy`` is the new evaluation)."""

    moved: float
    collections: list[Collection] = field(default_factory=list)
    interval_ended: bool = False
    accuracy: float | None = None


class IntervalRun:
    """The interval protocol on ``ep``, one control step at a time (module docstring)."""

    def __init__(self, ep: Episode) -> None:
        self.ep = ep
        proto = ep.protocol
        self.log = EpisodeLog(x_unit="s")
        env = ep.env
        self._rng = ep.rng("containers")
        self.positions = env.container_positions()
        self.classes = env.container_classes()
        self.d_far, self.d_close = ep.navigation.d_far, ep.navigation.d_close
        self._stock_units: tuple[np.ndarray, np.ndarray] | None = None
        if proto.stock_split == "by_items":
            self._stock_units = (env.scene_containers(), env.container_item_counts())
        self._base_stock = self._draw_stock() if proto.stock == "per_seed" else None
        self.stocked = np.ones(
            len(self.positions), dtype=bool
        )  # False: a spare container or an exhausted class
        if proto.spare_containers == "empty":
            from fiasco_sim.experiment.paper import spare_container_mask

            self.stocked &= ~spare_container_mask(self.classes, ep.rng("spare_containers"))
        self._remaining = ep.instances.remaining  # None: photos are reused
        self.visited: set[int] = set()
        self.collections = 0
        self.examples_offered = 0
        self.stock = np.zeros(len(self.positions), dtype=np.int64)
        self.ordering = np.zeros(0, dtype=np.int64)
        #: the current interval (0-based); equals ``n_intervals`` once the protocol is done
        self.interval = 0
        self.t_end = 0.0
        self._batch_X: list[np.ndarray] = []
        self._batch_y: list[np.ndarray] = []
        self._begun = False
        #: the belief of the detected field (``protocol.perception = "detected"``), else None
        self.perception: PerceivedField | None = None
        if proto.perception == "detected":
            from fiasco_sim.experiment.perceived import PerceivedField, ShowsBeliefs

            self.perception = PerceivedField(ep)
            if isinstance(ep.video, ShowsBeliefs):
                ep.video.show_beliefs(self.perception)

    @property
    def n_intervals(self) -> int:
        return int(self.ep.protocol.n_intervals)

    @property
    def done(self) -> bool:
        """True once the last interval has ended."""
        return self._begun and self.interval >= self.n_intervals

    def begin(self) -> None:
        """Initial training, reset, first evaluation and ranking; the first interval starts."""
        if self._begun:
            raise FiascoError("an interval run can begin only once")
        self._begun = True
        self.ordering = self.ep.start(self.log, 0.0)
        self.log.add_collected(0.0, 0)
        for cls in np.unique(self.classes):  # the initial set may have used a class up
            if self._remaining(int(cls)) == 0:
                self.stocked[self.classes == cls] = False
        self._start_interval()

    def _start_interval(self) -> None:
        proto = self.ep.protocol
        self.stock = self._base_stock.copy() if self._base_stock is not None else self._draw_stock()
        self.stock[~self.stocked] = 0
        self.ep.new_interval()
        self.t_end = (self.interval + 1) * proto.interval_s
        self._batch_X, self._batch_y = [], []
        if self.perception is not None:
            self.perception.start_interval(self.ordering, self.stocked)

    def _draw_stock(self) -> np.ndarray:
        """One stock per container: a ``container_examples`` count each, or with
        ``protocol.stock_split = "by_items"`` one count per scene container shared among its
        containers by their items (:mod:`~fiasco_sim.experiment.stock`)."""
        lo, hi = self.ep.protocol.container_examples
        if self._stock_units is None:
            return self._rng.integers(lo, hi + 1, size=len(self.positions))
        unit, items = self._stock_units
        totals = self._rng.integers(lo, hi + 1, size=int(unit.max()) + 1)
        return split_by_items(totals, unit, items)

    def observe(self) -> ControlView:
        """The sensing of the current control step (draws the range scan's noise: call it
        once per step)."""
        env = self.ep.env
        pose = env.odometry_pose()
        true = env.true_pose()  # the robot does not move until advance()
        distance = np.hypot(*(self.positions - true[:2]).T)  # what the sensors measure
        perception = self.perception
        if perception is None:  # the oracle: true class and stock of every container in view
            visible = np.flatnonzero((distance <= self.d_far) & (self.stock > 0))
            classes = self.classes
        else:  # the belief: what the camera saw, classified by the learner
            perception.maybe_look(self.stock, env.time)
            belief = perception.belief
            visible = np.flatnonzero((distance <= self.d_far) & belief.known & belief.stocked)
            classes = perception.field_classes()  # believed unseen: the most wanted unseen class
        if self.ep.protocol.line_of_sight:
            visible = visible[env.in_sight(visible, true)]
        if perception is not None:
            perception.note_sources(visible)
        scan = env.range_scan()
        return ControlView(
            env.time,
            pose,
            scan,
            visible,
            env.observed_positions(visible, true, pose),
            classes[visible],
        )

    def advance(
        self, command: tuple[float, float, float], diag: NavCommand | None = None
    ) -> StepOutcome:
        """Hold ``command`` (robot frame) for one control step (shorter at an interval's end),
        collect every stocked container within ``d_close``; at the interval's end update the
        learner, evaluate, re-rank and start the next interval."""
        if not self._begun or self.done:
            raise FiascoError("advance() needs a begun interval run that is not done")
        ep, env, log = self.ep, self.ep.env, self.log
        classes, stock, remaining = self.classes, self.stock, self._remaining
        dt = min(ep.control_dt, self.t_end - env.time)
        if self.perception is not None:
            self.perception.note_step(diag, dt)
        moved = env.act(command, dt)
        log.distance_driven_m += moved
        out = StepOutcome(moved)
        true_xy = env.true_pose()[:2]
        reached = np.flatnonzero(
            (np.hypot(*(self.positions - true_xy).T) <= self.d_close) & (stock > 0)
        )
        for c in reached:
            cls = int(classes[c])
            left = remaining(cls)
            offered = int(stock[c]) if left is None else min(int(stock[c]), left)
            stock[c] = 0
            if self.perception is not None:
                self.perception.collected(int(c))
            if offered == 0:  # the class ran out at another container this step
                continue
            self.visited.add(int(c))
            self.collections += 1
            # the camera source returns fewer examples when an item is out of view
            X = ep.instances.examples(env, int(c), cls, offered)
            n = int(X.shape[0])
            self.examples_offered += offered
            self._batch_X.append(X)
            self._batch_y.append(np.full(n, cls, dtype=np.int64))
            log.count_examples(ep.class_name(cls), n)
            ep.note_collection(int(c), cls, n)
            out.collections.append(Collection(int(c), cls, n))
            if remaining(cls) == 0:  # used up: no longer offered
                self.stocked[classes == cls] = False
                stock[classes == cls] = 0
        ep.frame(log, self.ordering, diag=diag)
        while not self.done and env.time >= self.t_end - 1e-9:
            out.interval_ended = True
            out.accuracy = self._end_interval()
        return out

    def _end_interval(self) -> float:
        ep, env, log = self.ep, self.ep.env, self.log
        ep.update(log, env.time, self._batch_X, self._batch_y, collected=True)
        if (
            self.perception is not None
        ):  # the interval's counts, then the belief follows the new learner
            self.perception.end_interval()
        acc = ep.evaluate_at(log, env.time)
        log.add_collected(env.time, len({int(self.classes[c]) for c in self.visited}))
        self.ordering = ep.rank()
        ep.set_ordering(self.ordering)
        self.interval += 1
        ep.progress(self.interval, self.n_intervals, log)
        if self.interval < self.n_intervals:
            self._start_interval()
        return acc

    def end(self) -> EpisodeLog:
        """The filled log (after the last interval)."""
        if not self.done:
            raise FiascoError(
                f"the interval run is not done ({self.interval} of {self.n_intervals} intervals)"
            )
        ep, env, log = self.ep, self.ep.env, self.log
        log.sim_time_s = env.time
        log.collisions = env.collision_count()
        ep.record_navigation(log)
        ep.record_strategy(log)
        log.extra["containers_visited"] = len(self.visited)
        log.extra["container_collections"] = self.collections
        log.extra["classes_collected"] = log.curve_classes_collected[-1]
        log.extra["examples_offered"] = self.examples_offered  # stock of the containers collected
        log.extra["containers_stocked"] = int(
            self.stocked.sum()
        )  # at the end (spares and used-up classes excluded)
        if self.perception is not None:
            log.extra["perception"] = self.perception.summary()
        return log


@register_protocol("interval", unit="interval", length=lambda protocol: protocol.n_intervals)
def run_interval(ep: Episode) -> EpisodeLog:
    """Run the interval protocol on ``ep`` with its navigator; returns the filled log."""
    run = IntervalRun(ep)
    run.begin()
    while not run.done:
        view = run.observe()
        command, diag = ep.navigate(
            view.time, view.pose, view.scan, view.positions, view.classes, view.visible
        )
        run.advance(command, diag)
    return run.end()
