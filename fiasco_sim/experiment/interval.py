"""The interval protocol (the paper's simulation): explore, collect, update, evaluate, re-rank.

Each interval the robot explores for ``protocol.interval_s`` seconds of simulated time with
the navigator (forces from the current ACS ordering). Containers within ``d_far`` of the
robot and not hidden behind a wall (``protocol.line_of_sight``) are what it observes; a
non-empty container within ``d_close`` of the robot's *true* position is collected (its whole stock of 5–9 examples, then it is empty
until the next interval's restock; the camera source may see fewer of them). The published
protocol's choices (``protocol.stock``, ``spare_containers``, ``reuse_photos``): stocks drawn
once per seed and restocked to them; spare containers never stocked; a class whose photos
are used up no longer offered (its containers count as empty). After the
interval the learner is updated with the examples collected, evaluated on the fixed test set
of all scene classes, and the classes are re-ranked for the navigator.
"""

from __future__ import annotations

import numpy as np

from fiasco_sim.experiment.episode import Episode
from fiasco_sim.experiment.record import EpisodeLog


def run_interval(ep: Episode) -> EpisodeLog:
    """Run the interval protocol on ``ep``; returns the filled log."""
    proto = ep.protocol
    log = EpisodeLog(x_unit="s")
    env = ep.env
    rng = ep.rng("containers")
    positions = env.container_positions()
    classes = env.container_classes()
    d_far, d_close = ep.navigation.d_far, ep.navigation.d_close
    lo, hi = proto.container_examples
    base_stock = rng.integers(lo, hi + 1, size=len(positions)) if proto.stock == "per_seed" else None
    stocked = np.ones(len(positions), dtype=bool)  # False: a spare container or an exhausted class
    if proto.spare_containers == "empty":
        from fiasco_sim.experiment.paper import spare_container_mask

        stocked &= ~spare_container_mask(classes, ep.rng("spare_containers"))
    remaining = getattr(ep.instances, "remaining", lambda c: None)  # None: photos are reused
    visited: set[int] = set()
    collections = 0
    examples_offered = 0

    ordering = ep.start(log, 0.0)
    log.add_collected(0.0, 0)
    for cls in np.unique(classes):  # the initial set may have used a class up
        if remaining(int(cls)) == 0:
            stocked[classes == cls] = False

    for k in range(proto.n_intervals):
        stock = base_stock.copy() if base_stock is not None else rng.integers(lo, hi + 1, size=len(positions))
        stock[~stocked] = 0
        ep.new_interval()
        t_end = (k + 1) * proto.interval_s
        batch_X: list[np.ndarray] = []
        batch_y: list[np.ndarray] = []
        while env.time < t_end - 1e-9:
            pose = env.odometry_pose()
            true = env.true_pose()  # the robot does not move until env.act below
            distance = np.hypot(*(positions - true[:2]).T)  # what the sensors measure
            visible = np.flatnonzero((distance <= d_far) & (stock > 0))
            if proto.line_of_sight:
                visible = visible[env.in_sight(visible, true)]
            scan = env.range_scan()
            command, diag = ep.navigate(env.time, pose, scan, env.observed_positions(visible, true, pose),
                                        classes[visible], visible)
            moved = env.act(command, min(ep.control_dt, t_end - env.time))
            log.distance_driven_m += moved
            true_xy = env.true_pose()[:2]
            reached = np.flatnonzero((np.hypot(*(positions - true_xy).T) <= d_close) & (stock > 0))
            for c in reached:
                cls = int(classes[c])
                left = remaining(cls)
                offered = int(stock[c]) if left is None else min(int(stock[c]), left)
                stock[c] = 0
                if offered == 0:  # the class ran out at another container this step
                    continue
                visited.add(int(c))
                collections += 1
                # the camera source returns fewer examples when an item is out of view
                X = ep.instances.examples(env, int(c), cls, offered)
                n = int(X.shape[0])
                examples_offered += offered
                batch_X.append(X)
                batch_y.append(np.full(n, cls, dtype=np.int64))
                log.count_examples(ep.class_name(cls), n)
                ep.note_collection(int(c), cls, n)
                if remaining(cls) == 0:  # used up: no longer offered
                    stocked[classes == cls] = False
                    stock[classes == cls] = 0
            ep.frame(log, ordering, diag=diag)
        ep.update(log, env.time, batch_X, batch_y)
        log.add_point(env.time, ep.evaluate())
        log.add_collected(env.time, len({int(classes[c]) for c in visited}))
        ordering = ep.rank()
        ep.set_ordering(ordering)
        ep.progress(k + 1, proto.n_intervals, log)
    log.sim_time_s = env.time
    log.collisions = env.collision_count()
    ep.record_navigation(log)
    log.extra["containers_visited"] = len(visited)
    log.extra["container_collections"] = collections
    log.extra["classes_collected"] = log.curve_classes_collected[-1]
    log.extra["examples_offered"] = examples_offered  # stock of the containers collected
    log.extra["containers_stocked"] = int(stocked.sum())  # at the end (spares and used-up classes excluded)
    return log
