"""The perceived field (``protocol.perception = "detected"``): the interval protocol's navigator
sees what the head camera sees.

At ``protocol.perception_hz`` looks per simulated second (a fixed grid of times: look k at
``k / perception_hz`` s), the head turns to the next angle of a scan pattern (:data:`SCAN_PANS`
at tilt :data:`SCAN_TILT`, relative to the base: the robot keeps sweeping the shelves on both
sides of its way, as a robot searching a store would) and the frame goes through the episode's
detector (the configured one in ``camera`` mode, the oracle on the segmentation render in
``dataset`` mode, as in the request protocol). Each detection is placed in the world from the
depth image and the camera pose (:mod:`fiasco_sim.perception.placement`), moved into the
robot's odometry frame (drift shifts it as it shifts everything the robot senses) and
associated to a container through the map's item places
(:mod:`fiasco_sim.perception.belief`). The detections a container's belief still wants
(:meth:`~fiasco_sim.perception.belief.ContainerBelief.wants_view`) are described in one batch
(``camera``: their crops through the backbone; ``dataset``: a photo of the container's class,
the source's ``detection_features``) and classified in one batch by the *current* learner; the
belief re-predicts its stored views after every learner update.

The field's sources are the containers with a believed class that are believed stocked, within
``d_far`` and not hidden by a wall (the oracle's rule, applied to the belief), at their map
place, each with its *believed* class. Collection at ``d_close`` is the protocol's: true label,
true stock.

Counted per interval and in total (``record.extra["perception"]``): frames, detections,
detections associated to a container, views classified, field sources per control step and the
share of them whose believed class is the true one, the wanted containers (stocked, true class
in the first quartile of the interval's ACS ordering) and the share of them never perceived by
the interval's end, and the simulated seconds the field drove to a target whose believed class
was wrong.

**Open set** (``protocol.novelty = "distance"``): a classified view whose feature lies farther
than ``protocol.novelty_scale`` × D from every centroid of the learner's cluster space (D: the
space's ``distance_threshold``) is *novel*; a container whose views are mostly novel is believed
to hold a class the learner has not learned (:data:`~fiasco_sim.perception.belief.UNSEEN`), and
the field gives it the force of the *most wanted unseen class* of the interval's ACS ordering
(the first class of the ordering that the learner has not learned: under ``learner.unseen =
"first"`` the ordering's first class, so the first quartile's force; under ``"extreme"`` that
class's place, where the published rule's tie put it). When every scene class is learned no view
is novel. Counted beside the rest: views found novel and how many of them were right (the
container's true class not learned at that time), source-steps believed unseen and right, and
the distance ratio (nearest centroid / D) of every classified view against whether its true
class was learned (``novelty_scan``: the share found novel at several scales), which is what the
default scale was chosen from (docs/perception.md).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

import numpy as np

from fiasco_sim.contracts import ClusterSpaceView, HasClusterSpace
from fiasco_sim.errors import ConfigError
from fiasco_sim.experiment.rate_grid import grid_index
from fiasco_sim.navigation.command import CommandState
from fiasco_sim.perception.belief import UNSEEN, ContainerBelief, associate
from fiasco_sim.perception.novelty import nearest_centroid_distance
from fiasco_sim.perception.placement import back_project

if TYPE_CHECKING:
    from fiasco_sim.experiment.environment import HeadView
    from fiasco_sim.experiment.episode import Episode
    from fiasco_sim.navigation.navigator import NavCommand


@runtime_checkable
class CropsFeatures(Protocol):
    """An instance source that featurises many boxes of one frame in one batch
    (:class:`~fiasco_sim.experiment.camera.CameraInstances`): features and the kept box indices,
    of frames rendered at ``Episode.frame_size`` (the camera its examples come from, so the field
    classifies crops like the ones the learner learned from)."""

    def crop_features(
        self, rgb: np.ndarray, boxes: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]: ...


@runtime_checkable
class ShowsBeliefs(Protocol):
    """A frame sink that draws the detected field's belief on its map (the video): the interval
    protocol hands it the :class:`PerceivedField`."""

    def show_beliefs(self, field: PerceivedField) -> None: ...


#: head pan angles (rad, + left of the base's heading) of the scan, one per look, repeated
SCAN_PANS = (0.0, 0.5, 1.0, 0.5, 0.0, -0.5, -1.0, -0.5)
#: head tilt (rad, + down) of the scan: container tops 2-8 m away lie 0.05-0.25 rad below the camera
SCAN_TILT = 0.15
#: a detection belongs to a container when it lies within this many metres of one of its item places
ASSOCIATION_GATE = 0.3
#: views (classified detections) kept per container
MAX_VIEWS = 6
#: a container with MAX_VIEWS views is classified again only from a place this far (m) from its
#: views
NEW_VIEW_DISTANCE = 1.0
#: depths beyond this (m) are no surface (the far plane)
MAX_DEPTH = 30.0

_COUNTS = (
    "frames",
    "detections",
    "associated",
    "classified",
    "reclassified",
    "sources",
    "sources_right",
    "wanted",
    "wanted_never_perceived",
    "novel_views",
    "novel_views_right",
    "views_class_unseen",
    "unseen_sources",
    "unseen_sources_right",
)
#: novelty scales (multiples of D) at which the record's ``novelty_scan`` counts the views found
#: novel
NOVELTY_SCAN = (0.5, 0.75, 1.0, 1.25, 1.5, 1.75, 2.0, 2.5, 3.0)


def cluster_space(learner: object) -> ClusterSpaceView | None:
    """The learner's Agg-Var cluster space, or None (a learner without one, or not fitted yet):
    the one place the perceived field reads it, through the ``HasClusterSpace`` capability."""
    return learner.cluster_space_ if isinstance(learner, HasClusterSpace) else None


def _shares(row: dict[str, Any]) -> dict[str, Any]:
    row["share_sources_right"] = row["sources_right"] / row["sources"] if row["sources"] else None
    row["share_wanted_never_perceived"] = (
        row["wanted_never_perceived"] / row["wanted"] if row["wanted"] else None
    )
    row["share_novel_views_right"] = (
        row["novel_views_right"] / row["novel_views"] if row["novel_views"] else None
    )
    return row


class PerceivedField:
    """The belief the detected field reads, filled from head-camera looks (module docstring).

    ``classifier`` (``X -> labels``) replaces the episode's learner for classifying views (tests
    give an exact or a wrong-on-purpose one); default: the current learner. ``novelty_test``
    (``X -> bool``) likewise replaces the distance test of ``protocol.novelty``."""

    def __init__(
        self,
        ep: Episode,
        classifier: Callable[[np.ndarray], np.ndarray] | None = None,
        novelty_test: Callable[[np.ndarray], np.ndarray] | None = None,
    ) -> None:
        self.ep = ep
        env = ep.env
        self.period = 1.0 / float(ep.protocol.perception_hz)
        self.classes = env.container_classes()
        slots, owner = env.item_slots()
        self._slots, self._owner = slots[:, :2], owner
        self.belief = ContainerBelief(len(self.classes), MAX_VIEWS, NEW_VIEW_DISTANCE)
        self.classifier = classifier
        self._looks = 0
        self._scan = 0
        self._need_item_map = ep.detector.name == "oracle"
        self._need_rgb = not self._need_item_map or bool(ep.instances.needs_rgb)
        self._size = ep.frame_size
        self.intervals: list[dict[str, Any]] = []
        self._row: dict[str, Any] = {}
        self._wanted = np.zeros(0, dtype=np.int64)
        self.novelty_test = novelty_test
        self.novelty = str(ep.protocol.novelty)
        self.novelty_scale = ep.protocol.novelty_scale_used
        #: class ids the learner has learned (refreshed after every update)
        self.learned = np.zeros(0, dtype=np.int64)
        #: the class whose force a container believed unseen gets (None: no unseen class left)
        self.stand_in: int | None = None
        self._centroids: np.ndarray | None = None  # None: no cluster space (or not fitted)
        self._D = float("nan")
        self._ratios: list[
            tuple[float, bool]
        ] = []  # (nearest centroid / D, true class learned) per view

    # ------------------------------------------------------------------ looks
    def due(self, now: float) -> bool:
        """Whether the next look of the fixed-rate grid is due at simulated time ``now``."""
        return grid_index(now, self.period) >= self._looks

    def maybe_look(self, stock: np.ndarray, now: float) -> None:
        """Look once when a look is due (the grid's missed looks are skipped, not made up)."""
        if self.due(now):
            self._looks = grid_index(now, self.period) + 1
            self.look(stock, now)

    def predict(self, X: np.ndarray) -> np.ndarray:
        """Class labels of feature rows: the classifier's, else the current learner's (-1
        untrained)."""
        if self.classifier is not None:
            return np.asarray(self.classifier(X), dtype=np.int64)
        learner = self.ep.learner
        if not hasattr(learner, "classes_"):
            return np.full(X.shape[0], -1, dtype=np.int64)
        return np.asarray(learner.predict(X), dtype=np.int64)

    def look(
        self, stock: np.ndarray, now: float, pan: float | None = None, tilt: float = SCAN_TILT
    ) -> None:
        """Turn the head to the scan's next angle (or ``pan``, ``tilt``), render, detect, place,
        associate, classify what the belief wants and fuse it."""
        env = self.ep.env
        if pan is None:
            pan = SCAN_PANS[self._scan % len(SCAN_PANS)]
            self._scan += 1
        env.sim.set_head(float(pan), float(tilt), instant=True)
        view = env.head_view(self._need_rgb, self._need_item_map, self._size)
        detections = self.ep.detector.detect(view.rgb, view.item_map)  # type: ignore[arg-type]
        self._count("frames")
        self._count("detections", len(detections))
        if not detections:
            return
        boxes = np.array([d.box for d in detections], dtype=np.float64)
        points, ok = back_project(
            boxes, view.depth, view.fovy, view.position, view.rotation, MAX_DEPTH
        )
        true, odom = env.true_pose(), env.odometry_pose()
        from fiasco_sim.navigation.navigator import items_in_odometry_frame

        believed = np.full((len(boxes), 2), np.nan)
        if ok.any():
            believed[ok] = items_in_odometry_frame(true, odom, points[ok, :2])
        containers = associate(believed, self._slots, self._owner, ASSOCIATION_GATE)
        here = odom[:2]
        wanted: list[tuple[int, int]] = []
        for k, c in enumerate(containers):
            if c < 0:
                continue
            self._count("associated")
            self.belief.seen(int(c), bool(stock[c] > 0), now)
            if all(c != w for _, w in wanted) and self.belief.wants_view(int(c), here):
                wanted.append((k, int(c)))
        if not wanted:
            return
        X, kept = self._features(view, boxes, wanted)
        if X.shape[0] == 0:
            return
        labels = self.predict(X)
        containers_kept = np.array([wanted[row][1] for row in kept], dtype=np.int64)
        class_unseen = ~np.isin(self.classes[containers_kept], self.learned)
        distance = None
        if self._centroids is not None and self._centroids.size:
            distance = nearest_centroid_distance(X, self._centroids)
            self._ratios.extend(
                zip((distance / self._D).tolist(), (~class_unseen).tolist(), strict=True)
            )
        novel = self.novel(X, distance)
        for j, (row, label) in enumerate(zip(kept, labels, strict=True)):
            self.belief.add_view(wanted[row][1], X[j], here, int(label), bool(novel[j]))
        self._count("classified", X.shape[0])
        self._count("novel_views", int(novel.sum()))
        self._count("novel_views_right", int(np.sum(novel & class_unseen)))
        self._count("views_class_unseen", int(class_unseen.sum()))

    # ------------------------------------------------------------------ open set
    def refresh_learned(self) -> None:
        """Read what the learner has learned now: its classes and its cluster space's centroids and
        D."""
        learner = self.ep.learner
        fitted = hasattr(learner, "classes_")
        self.learned = (
            np.asarray(learner.classes_, dtype=np.int64) if fitted else np.zeros(0, dtype=np.int64)
        )
        space = cluster_space(learner) if fitted else None
        if fitted and space is None and self.novelty == "distance" and self.novelty_test is None:
            raise ConfigError(
                f'protocol.novelty: "distance" needs a learner that keeps a cluster space, which '
                f"{type(learner).__name__} does not (SLDA, CEC and FACT keep one only with a "
                "cluster-statistic learner.acs); use FIASco or the batch SVM, or set "
                'protocol.novelty = "none"'
            )
        if space is None or space.n_clusters == 0:
            self._centroids, self._D = None, float("nan")
            return
        self._centroids = np.concatenate([space.clusters_of(c)[0] for c in space.classes])
        self._D = float(space.distance_threshold)

    def novel(self, X: np.ndarray, distance: np.ndarray | None = None) -> np.ndarray:
        """Which feature rows are novel (``protocol.novelty``; none while no unseen class is left);
        ``distance``: their nearest-centroid distances when already computed."""
        n = np.asarray(X).shape[0]
        if self.novelty_test is not None:
            return np.asarray(self.novelty_test(X), dtype=bool).reshape(n)
        if self.novelty != "distance" or not np.isin(self.classes, self.learned, invert=True).any():
            return np.zeros(n, dtype=bool)
        if self._centroids is None:  # nothing learned yet: everything is new
            return np.ones(n, dtype=bool)
        if distance is None:
            distance = nearest_centroid_distance(X, self._centroids)
        return np.asarray(distance) > self.novelty_scale * self._D

    def field_classes(self) -> np.ndarray:
        """Per container the class id the field reads: the believed class, and for a container
        believed unseen the most wanted unseen class of the ordering (:attr:`stand_in`)."""
        believed = self.belief.believed
        if self.stand_in is None or not (believed == UNSEEN).any():
            return believed
        return np.where(believed == UNSEEN, self.stand_in, believed)

    def right(self, containers: np.ndarray) -> np.ndarray:
        """Whether each container's belief is right: the believed class is its true class, or it is
        believed unseen and its true class is not learned."""
        c = np.asarray(containers, dtype=np.int64)
        believed, true = self.belief.believed[c], self.classes[c]
        return (believed == true) | ((believed == UNSEEN) & ~np.isin(true, self.learned))

    def _features(
        self, view: HeadView, boxes: np.ndarray, wanted: list[tuple[int, int]]
    ) -> tuple[np.ndarray, list[int]]:
        """Features of the wanted detections in one batch, and which of them (indices into
        ``wanted``) gave one (a crop may be too small)."""
        instances = self.ep.instances
        if instances.needs_rgb and isinstance(instances, CropsFeatures) and view.rgb is not None:
            X, picked = instances.crop_features(view.rgb, boxes[[k for k, _ in wanted]])
            return np.asarray(X, np.float32), [int(i) for i in picked]
        rows, kept = [], []
        for i, (k, c) in enumerate(wanted):
            x = instances.detection_features(
                self.ep.env, c, int(self.classes[c]), view.rgb, tuple(boxes[k])
            )
            if x.shape[0]:
                rows.append(x[0])
                kept.append(i)
        return (np.stack(rows).astype(np.float32) if rows else np.zeros((0, 1), np.float32)), kept

    # ------------------------------------------------------------------ protocol hooks
    def start_interval(self, ordering: np.ndarray, stocked: np.ndarray) -> None:
        """A new interval: its wanted containers (stocked, true class in the ordering's Q1)."""
        from fiasco_sim.navigation.potential_field import quartile_of_rank

        order = np.asarray(ordering, dtype=np.int64)
        first = set(order[quartile_of_rank(len(order)) == 0].tolist()) if len(order) else set()
        self.refresh_learned()
        unseen = order[~np.isin(order, self.learned)]
        self.stand_in = int(unseen[0]) if unseen.size else None
        self._wanted = np.flatnonzero(stocked & np.isin(self.classes, sorted(first)))
        self._row = {name: 0 for name in _COUNTS}
        self._row["wrong_target_s"] = 0.0

    def note_sources(self, sources: np.ndarray) -> None:
        """The field's sources of one control step."""
        self._count("sources", len(sources))
        self._count("sources_right", int(self.right(sources).sum()))
        unseen = self.belief.believed[sources] == UNSEEN
        self._count("unseen_sources", int(unseen.sum()))
        self._count("unseen_sources_right", int(np.sum(unseen & self.right(sources))))

    def note_step(self, diag: NavCommand | None, dt: float) -> None:
        """One control step of ``dt`` s: count it if the field drove to a wrongly believed
        target."""
        if diag is None or diag.target_id is None or diag.state != CommandState.FIELD:
            return
        target = diag.target_id
        t = int(target)
        if 0 <= t < len(self.classes) and not self.right(np.array([t]))[0]:
            self._row["wrong_target_s"] += float(dt)

    def collected(self, container: int) -> None:
        """The robot emptied ``container`` (it knows it is empty now)."""
        self.belief.emptied(container)

    def end_interval(self) -> None:
        """Close the interval's counts, then re-predict the stored views with the updated
        learner."""
        row = self._row
        row["wanted"] = int(len(self._wanted))
        row["wanted_never_perceived"] = int(np.sum(~self.belief.known[self._wanted]))
        row["wrong_target_s"] = round(float(row["wrong_target_s"]), 6)
        row["known_containers"] = int(self.belief.known.sum())
        everyone = np.arange(len(self.classes))
        row["known_right"] = int(np.sum(self.belief.known & self.right(everyone)))
        row["believed_unseen"] = int(self.belief.unseen.sum())
        row["believed_unseen_right"] = int(np.sum(self.belief.unseen & self.right(everyone)))
        # the learner was updated: novelty is tested against what it knows now
        self.refresh_learned()
        row["reclassified"] = self.belief.reclassify(self.predict, self.novel)
        self.intervals.append(_shares(row))

    def summary(self) -> dict[str, Any]:
        """Per interval and total counts (``record.extra["perception"]``)."""
        total: dict[str, Any] = {
            name: int(sum(r[name] for r in self.intervals)) for name in _COUNTS
        }
        total["wrong_target_s"] = round(float(sum(r["wrong_target_s"] for r in self.intervals)), 6)
        return {
            "mode": "detected",
            "hz": float(self.ep.protocol.perception_hz),
            "detector": self.ep.detector.name,
            "scan_pans": list(SCAN_PANS),
            "scan_tilt": SCAN_TILT,
            "novelty": self.novelty,
            "novelty_scale": self.novelty_scale,
            "novelty_scan": self._novelty_scan(),
            "per_interval": self.intervals,
            "total": _shares(total),
        }

    def _novelty_scan(self) -> dict[str, Any]:
        """Per scale of :data:`NOVELTY_SCAN`, how many classified views (tested when classified)
        would be novel, split by whether their container's true class was learned."""
        r = np.array([x for x, _ in self._ratios])
        learned = np.array([k for _, k in self._ratios], dtype=bool)
        return {
            "scales": list(NOVELTY_SCAN),
            "known_class_views": int(learned.sum()),
            "unseen_class_views": int((~learned).sum()),
            "known_novel": [int(np.sum(r[learned] > s)) for s in NOVELTY_SCAN],
            "unseen_novel": [int(np.sum(r[~learned] > s)) for s in NOVELTY_SCAN],
            "median_ratio_known": float(np.median(r[learned])) if learned.any() else None,
            "median_ratio_unseen": float(np.median(r[~learned])) if (~learned).any() else None,
        }

    def _count(self, name: str, n: int = 1) -> None:
        self._row[name] = self._row.get(name, 0) + int(n)
