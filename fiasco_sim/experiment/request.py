"""The request protocol (the paper's real-robot run): relocate, search, detect, choose, fetch.

One request:

1. **relocate** — turn once in place recording range scans, build the occupancy grid, pick a
   random known-free end location 1.5–4 m away (seeded) and drive there with the navigator
   (all of it :func:`fiasco_sim.navigation.episode.relocate`);
2. **search** — sweep the head camera (``SEARCH_PANS`` x ``SEARCH_TILTS``), render, detect items
   (the oracle detector on the segmentation render in ``dataset`` mode; the configured
   detector on the RGB frame in ``camera`` mode);
3. **classify** each detected container with the current learner;
4. **choose** the most wanted predicted class weighted by distance: maximise
   ``wanted(pred) / max(distance, d_close)`` with ``wanted = 1 - rank / n_classes`` (1 for the
   top of the ACS ordering) — containers already fetched in the last request are skipped;
5. **drive** there (:func:`~fiasco_sim.navigation.episode.navigate_to`; only the chosen
   container is given to the navigator, as the target),
   **point** at it (then lower the arm), receive its **true label and**
   ``request_examples`` examples.

The learner is updated after every request and evaluated at the start and every
``eval_every`` requests (and after the last). A search that finds nothing relocates again
(up to ``MAX_SEARCHES`` times) before the request is given up (counted in ``extra``).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, cast

import numpy as np

from fiasco_sim.errors import FiascoError
from fiasco_sim.experiment.assembly import register_protocol
from fiasco_sim.experiment.episode import Episode
from fiasco_sim.experiment.record import EpisodeLog

if TYPE_CHECKING:
    from fiasco_sim.contracts import Box
    from fiasco_sim.navigation.episode import StepHook
    from fiasco_sim.navigation.navigator import NavCommand, Navigator, Observation

SEARCH_PANS = (-1.2, -0.6, 0.0, 0.6, 1.2)
SEARCH_TILTS = (0.3, 0.6)  # items on tables 1.5-4 m away sit 0.2-0.6 rad below the horizon
MAX_SEARCHES = 3


@register_protocol("request", unit="request", length=lambda protocol: protocol.n_requests)
def run_request(ep: Episode) -> EpisodeLog:
    """Run the request protocol on ``ep``; returns the filled log."""
    proto = ep.protocol
    env = ep.env
    log = EpisodeLog(x_unit="requests")
    rng = ep.rng("relocate")
    positions = env.container_positions()
    classes = env.container_classes()
    ordering = ep.start(log, 0)
    log.add_collected(0, 0)
    fetched_classes: set[int] = set()
    last_fetched: int | None = None
    given_up = 0
    arrivals_missed = 0
    for r in range(1, proto.n_requests + 1):
        choice = None
        for _ in range(MAX_SEARCHES):
            _relocate(ep, log, rng, ordering)
            choice = _search_and_choose(ep, log, ordering, positions, last_fetched)
            if choice is not None:
                break
        if choice is None:
            given_up += 1
        else:
            container, predicted = choice
            arrived = _drive_to(ep, log, ordering, container, positions[container])
            if not arrived:
                arrivals_missed += 1
            else:
                # point (shown in the video), then lower the arm before moving again: an arm left
                # raised sweeps through tables and items on the next turn
                side = env.sim.point_at(env.container_point(container), instant=True)
                ep.frame(log, ordering, force=True)
                x, y, _ = env.true_pose()
                env.sim.point_at((x, y, -50.0), arm=side, instant=True)
                cls = int(classes[container])
                X = ep.instances.examples(env, container, cls, proto.request_examples)
                log.count_examples(ep.class_name(cls), X.shape[0])
                ep.note_collection(container, cls, X.shape[0], predicted=predicted)
                ep.update(log, r, [X], [np.full(X.shape[0], cls, dtype=np.int64)], collected=True)
                last_fetched = container
                fetched_classes.add(cls)
                ordering = ep.rank()
                ep.set_ordering(ordering)
        if r % proto.eval_every == 0 or r == proto.n_requests:
            ep.evaluate_at(log, r)
            log.add_collected(r, len(fetched_classes))
        ep.progress(r, proto.n_requests, log)
    log.sim_time_s = env.time
    log.collisions = env.collision_count()
    ep.record_navigation(log)
    ep.record_strategy(log)
    log.extra.update(
        {
            "requests_given_up": given_up,
            "targets_not_reached": arrivals_missed,
            "classes_collected": len(fetched_classes),
        }
    )
    return log


def _navigator(ep: Episode) -> Navigator:
    """The episode's navigator as the navigation package's class (the legs drive its modes)."""
    from fiasco_sim.navigation.navigator import Navigator

    if not isinstance(ep.navigator, Navigator):
        raise FiascoError(
            f"the request protocol needs a navigation mode, got {type(ep.navigator).__name__}"
        )
    return ep.navigator


def _relocate(ep: Episode, log: EpisodeLog, rng: np.random.Generator, ordering: np.ndarray) -> None:
    """Scan turn, then drive to a random known-free spot 1.5–4 m away (navigation's
    :func:`relocate`)."""
    from fiasco_sim.navigation.episode import relocate

    relocate(
        ep.env,
        _navigator(ep),
        rng,
        _pull_class(ordering),
        ep.protocol.request_timeout_s,
        on_step=_step_hook(ep, log, ordering),
    )


def _search_and_choose(
    ep: Episode,
    log: EpisodeLog,
    ordering: np.ndarray,
    positions: np.ndarray,
    last_fetched: int | None,
) -> tuple[int, int] | None:
    """Sweep the head, detect and classify; the (container, predicted class) to fetch, if any."""
    env = ep.env
    seen: dict[int, tuple[int, float]] = {}  # container -> (predicted class, distance)
    for pan, tilt in ((p, t) for t in SEARCH_TILTS for p in SEARCH_PANS):
        env.sim.set_head(pan, tilt, instant=True)
        frame = env.look(need_rgb=ep.instances.needs_rgb, size=ep.frame_size)
        shown: list[tuple[Box, str]] = []
        # rgb is None only when the source needs no pixels (the oracle, which reads item_map)
        for det in ep.detector.detect(cast(np.ndarray, frame.rgb), frame.item_map):
            container = env.container_of_item(det.item_id) if det.item_id is not None else None
            if container is None or container in seen or container == last_fetched:
                continue
            cls = int(env.container_classes()[container])
            X = ep.instances.detection_features(env, container, cls, frame.rgb, det.box)
            if X.shape[0] == 0:
                continue
            predicted = int(ep.learner.predict(X)[0]) if hasattr(ep.learner, "classes_") else -1
            distance = float(np.hypot(*(positions[container] - env.true_pose()[:2])))
            seen[container] = (predicted, distance)
            shown.append((det.box, ep.class_name(predicted) if predicted >= 0 else "?"))
        ep.frame(log, ordering, detections=shown, force=True)
    env.sim.set_head(0.0, 0.0, instant=True)
    if not seen:
        return None
    rank = {int(c): i for i, c in enumerate(ordering)}
    n = max(len(ordering), 1)
    best, best_score = None, -math.inf
    for container in sorted(seen):
        predicted, distance = seen[container]
        wanted = 1.0 - rank.get(predicted, 0) / n  # an untrained learner (-1) wants everything
        score = wanted / max(distance, ep.navigation.d_close)
        if score > best_score:
            best, best_score = container, score
    assert best is not None
    return best, seen[best][0]


def _pull_class(ordering: np.ndarray) -> int:
    """The class the target is labelled with: the most wanted, so every mode (the reactive
    field included) is pulled towards it."""
    return int(ordering[0]) if len(ordering) else 0


def _step_hook(ep: Episode, log: EpisodeLog, ordering: np.ndarray) -> StepHook:
    """After every control step of a leg: count the distance driven, offer a video frame."""

    def hook(obs: Observation | None, cmd: NavCommand | None, moved: float) -> None:
        log.distance_driven_m += moved
        ep.frame(log, ordering, diag=cmd)

    return hook


def _drive_to(
    ep: Episode, log: EpisodeLog, ordering: np.ndarray, container: int, goal: np.ndarray
) -> bool:
    """Drive to container ``container`` at world ``goal`` until truly within ``d_close`` or the
    request timeout (navigation's :func:`navigate_to`). Returns whether it arrived."""
    from fiasco_sim.navigation.episode import navigate_to

    env = ep.env
    nav = _navigator(ep)
    nav.reset(env.odometry_pose(), env.time)
    leg = navigate_to(
        env,
        nav,
        int(container),
        goal,
        _pull_class(ordering),
        ep.protocol.request_timeout_s,
        _step_hook(ep, log, ordering),
        reach=ep.navigation.d_close,
    )
    return leg.believed_arrival
