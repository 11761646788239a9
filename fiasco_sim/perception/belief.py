"""The robot's belief about the containers it has seen: which class, how sure, when, stocked or not.

Plain numpy (no MuJoCo), so the fusion is testable on arrays. The robot knows the map's item
*places* (``slots``: where items stand on the shelves and tables, and which container each
belongs to), not what stands there. A detection is placed in the world (``placement``) and
associated to the container of the nearest slot within ``gate`` metres (none: background or a
place of no container). Per container the belief keeps the backbone features of its last
``max_views`` views; its believed class is the majority vote of the *current* learner's
predictions of them (ties: the newest view's prediction), its confidence the share of that
vote. :meth:`ContainerBelief.reclassify` re-predicts every stored view after a learner update,
so the belief follows the learner. A container is believed stocked when it was last seen
stocked; the robot knows a container it collected is empty, and a restocked one is believed
empty until it is seen again.

A view of a container is worth classifying (:meth:`ContainerBelief.wants_view`) until it has
``max_views`` views, or when the robot stands at least ``new_view_distance`` m from every
place it saw it from (a new place); other detections only refresh "when last seen" and the
stock state, so the backbone runs on what changes the belief.

**Open set.** A view may also be marked *novel* (the caller's novelty test: its feature lies
far from everything the learner has learned, ``fiasco_sim.experiment.perceived``). A container
whose views are mostly novel (more than half) is believed to hold a class the learner has not
learned: ``believed`` is :data:`UNSEEN` and ``confidence`` the novel share. Otherwise the vote
runs over the predictions of its non-novel views (a novel view is no evidence for a known
class), and ``confidence`` is the winning class's share of all its views.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from fiasco_sim.errors import FiascoError

#: ``believed`` of a container that was never classified
UNKNOWN = -1
#: ``believed`` of a container whose views are mostly novel: some class the learner has not learned
UNSEEN = -2


def associate(
    points: np.ndarray, slots: np.ndarray, slot_container: np.ndarray, gate: float
) -> np.ndarray:
    """Container index (or -1) of each point: the container of the nearest slot within ``gate``
    (distance in the plane: x, y)."""
    pts = np.asarray(points, dtype=np.float64)
    pts = pts.reshape(0, 2) if pts.size == 0 else np.atleast_2d(pts)
    slots = np.asarray(slots, dtype=np.float64)
    out = np.full(len(pts), -1, dtype=np.int64)
    if len(pts) == 0 or slots.size == 0:
        return out
    d = np.hypot(pts[:, None, 0] - slots[None, :, 0], pts[:, None, 1] - slots[None, :, 1])
    d[~np.isfinite(d)] = np.inf
    nearest = np.argmin(d, axis=1)
    ok = d[np.arange(len(pts)), nearest] <= gate
    out[ok] = np.asarray(slot_container, dtype=np.int64)[nearest[ok]]
    return out


class ContainerBelief:
    """Per-container class belief fused from classified views (module docstring)."""

    def __init__(
        self, n_containers: int, max_views: int = 6, new_view_distance: float = 1.0
    ) -> None:
        if n_containers < 0 or max_views < 1 or not new_view_distance >= 0:
            raise FiascoError(
                "belief needs n_containers >= 0, max_views >= 1 and new_view_distance >= 0"
            )
        n = int(n_containers)
        self.max_views = int(max_views)
        self.new_view_distance = float(new_view_distance)
        self._features: list[list[np.ndarray]] = [[] for _ in range(n)]
        self._places: list[list[np.ndarray]] = [[] for _ in range(n)]
        self._predicted: list[list[int]] = [[] for _ in range(n)]
        self._novel: list[list[bool]] = [[] for _ in range(n)]
        #: believed class per container (UNKNOWN: never classified; UNSEEN: a class not learned)
        self.believed = np.full(n, UNKNOWN, dtype=np.int64)
        #: share of the container's views that voted for the believed class
        self.confidence = np.zeros(n)
        #: simulated time the container was last seen (-inf: never)
        self.last_seen = np.full(n, -np.inf)
        #: whether the container is believed to hold examples
        self.stocked = np.zeros(n, dtype=bool)

    @property
    def n_containers(self) -> int:
        return len(self._features)

    @property
    def known(self) -> np.ndarray:
        """Containers with a belief (a learned class or :data:`UNSEEN`)."""
        return self.believed != UNKNOWN

    @property
    def unseen(self) -> np.ndarray:
        """Containers believed to hold a class the learner has not learned."""
        return self.believed == UNSEEN

    def n_views(self, container: int) -> int:
        return len(self._features[int(container)])

    def wants_view(self, container: int, place: np.ndarray) -> bool:
        """Whether a new view of ``container`` from ``place`` (x, y) is worth classifying."""
        places = self._places[int(container)]
        if len(places) < self.max_views:
            return True
        here = np.asarray(place, dtype=np.float64)[:2]
        return bool(min(float(np.hypot(*(p - here))) for p in places) >= self.new_view_distance)

    def add_view(
        self,
        container: int,
        feature: np.ndarray,
        place: np.ndarray,
        predicted: int,
        novel: bool = False,
    ) -> None:
        """Store one classified view (the oldest goes once ``max_views`` are kept) and re-vote;
        ``novel``: the novelty test found the view unlike anything learned."""
        c = int(container)
        self._features[c].append(np.asarray(feature, dtype=np.float32).reshape(-1))
        self._places[c].append(np.asarray(place, dtype=np.float64)[:2].copy())
        self._predicted[c].append(int(predicted))
        self._novel[c].append(bool(novel))
        if len(self._features[c]) > self.max_views:
            del self._features[c][0], self._places[c][0], self._predicted[c][0], self._novel[c][0]
        self._vote(c)

    def seen(self, container: int, stocked: bool, time: float) -> None:
        """The container was seen at ``time``, holding examples or not."""
        c = int(container)
        self.last_seen[c] = float(time)
        self.stocked[c] = bool(stocked)

    def emptied(self, container: int) -> None:
        """The robot took everything from ``container``: it knows it is empty."""
        self.stocked[int(container)] = False

    def reclassify(
        self,
        predict: Callable[[np.ndarray], np.ndarray],
        novel: Callable[[np.ndarray], np.ndarray] | None = None,
    ) -> int:
        """Re-predict every stored view with ``predict`` (one batch) and, with ``novel``
        (``X -> bool``), re-test its novelty (none: no view is novel); re-vote; returns the
        number of views predicted."""
        rows = [(c, k) for c, feats in enumerate(self._features) for k in range(len(feats))]
        if not rows:
            return 0
        X = np.stack([self._features[c][k] for c, k in rows])
        labels = np.asarray(predict(X), dtype=np.int64).reshape(-1)
        if labels.shape[0] != len(rows):
            raise FiascoError(f"predict returned {labels.shape[0]} labels for {len(rows)} views")
        flags = (
            np.zeros(len(rows), dtype=bool)
            if novel is None
            else np.asarray(novel(X), dtype=bool).reshape(-1)
        )
        if flags.shape[0] != len(rows):
            raise FiascoError(f"novelty test returned {flags.shape[0]} flags for {len(rows)} views")
        for (c, k), label, flag in zip(rows, labels, flags, strict=True):
            self._predicted[c][k] = int(label)
            self._novel[c][k] = bool(flag)
        for c in {c for c, _ in rows}:
            self._vote(c)
        return len(rows)

    def _vote(self, c: int) -> None:
        n_views, n_novel = len(self._novel[c]), sum(self._novel[c])
        if n_views and 2 * n_novel > n_views:  # mostly novel: a class the learner has not learned
            self.believed[c], self.confidence[c] = UNSEEN, n_novel / n_views
            return
        preds = [
            p
            for p, new in zip(self._predicted[c], self._novel[c], strict=True)
            if p >= 0 and not new
        ]
        if not preds:
            self.believed[c], self.confidence[c] = UNKNOWN, 0.0
            return
        labels, counts = np.unique(np.asarray(preds), return_counts=True)
        best = labels[counts == counts.max()]
        if best.size > 1:  # a tie: the newest view among the tied classes decides
            newest = next(p for p in reversed(preds) if p in set(best.tolist()))
            choice = int(newest)
        else:
            choice = int(best[0])
        self.believed[c] = choice
        self.confidence[c] = float(counts[labels == choice][0]) / len(preds)
