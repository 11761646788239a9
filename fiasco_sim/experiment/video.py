"""Episode videos: the head-camera view beside a top-down map, as an mp4 (imageio-ffmpeg).

The map is one orthographic render of the scene (items do not move), redrawn each frame with
the robot's trail, containers coloured by their class's ACS quartile (Q1 red … Q4 blue; grey
when emptied; with the detected field, by their *believed* class's quartile, a dark ring while
never classified and a white cross where the belief is wrong), the potential-field force
arrows or the planned path, the current target, and an inset of the accuracy curve so far.
During a request search the head view shows the detections with the learner's predicted
labels. A frame is taken at the first control step at or after each ``k / fps`` seconds of
simulated time (and at every search look), so the video plays in simulated real time. The file
is written to a temporary name and renamed (fsync'd) when the episode ends: never half-written.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from fiasco_sim.errors import FiascoError
from fiasco_sim.experiment.rate_grid import grid_index
from fiasco_sim.navigation.command import CommandState
from fiasco_sim.navigation.potential_field import quartile_of_rank
from fiasco_sim.storage import AtomicFile

if TYPE_CHECKING:
    from fiasco_sim.experiment.environment import SimEnvironment
    from fiasco_sim.experiment.episode import Detections, Episode
    from fiasco_sim.experiment.perceived import PerceivedField
    from fiasco_sim.experiment.record import EpisodeLog
    from fiasco_sim.navigation.navigator import NavCommand

QUARTILE_COLOURS = ((220, 40, 40), (240, 150, 30), (60, 160, 230), (40, 70, 200))  # RGB, Q1..Q4
EMPTY_COLOUR = (150, 150, 150)
UNKNOWN_COLOUR = (60, 60, 60)  # a container the detected field has never classified (a ring)
HEAD_SIZE = (320, 240)
MAP_SIZE = 480


def head_box(box: Sequence[float], frame_size: tuple[int, int]) -> tuple[int, int, int, int]:
    """A detection box in search-frame pixels (``frame_size``: width, height, the instance
    source's frame size) as integer pixels of the video's head view (:data:`HEAD_SIZE`)."""
    sx, sy = HEAD_SIZE[0] / frame_size[0], HEAD_SIZE[1] / frame_size[1]
    x0, y0, x1, y1 = (float(v) for v in box)
    return int(x0 * sx), int(y0 * sy), int(x1 * sx), int(y1 * sy)


class FrameComposer:
    """Draws an episode's frames (head view beside the top-down map) without writing them;
    :class:`VideoRecorder` writes them to a file, the Gymnasium environment's ``render`` returns
    them (:mod:`fiasco_sim.envs`)."""

    def __init__(self, env: SimEnvironment) -> None:
        self.env = env
        sim = env.sim
        self._map = np.ascontiguousarray(sim.render_top(MAP_SIZE, MAP_SIZE, quality="fast"))
        self._origin, self._scale = sim.top_view_transform(MAP_SIZE, MAP_SIZE)
        self._beliefs: PerceivedField | None = None
        self.clear()

    def clear(self) -> None:
        """Forget the trail, the emptied containers and the events (a new episode)."""
        self._trail: list[np.ndarray] = []
        self._emptied: set[int] = set()
        self._event: tuple[float, int, int, int | None] | None = None
        self._collected: set[int] = set()  # classes collected so far (shown live)
        self._diag: NavCommand | None = None

    def show_beliefs(self, field: PerceivedField) -> None:
        """Draw ``field``'s belief on the map instead of the true classes (detected field)."""
        self._beliefs = field

    # ----------------------------------------------------------------- events
    def note_collection(
        self, container: int, class_id: int, n: int, predicted: int | None = None
    ) -> None:
        self._emptied.add(int(container))
        self._collected.add(int(class_id))
        self._event = (self.env.time, int(n), int(class_id), predicted)

    def track(self, diag: NavCommand | None = None) -> None:
        """Extend the trail with the robot's true position; keep ``diag`` (a navigator command,
        drawn as force arrows or path) unless it is None."""
        self._trail.append(self.env.true_pose()[:2].copy())
        if diag is not None:
            self._diag = diag

    def new_interval(self) -> None:
        """Containers are restocked: draw them in colour again."""
        self._emptied.clear()

    def compose(
        self,
        ep: Episode,
        log: EpisodeLog,
        ordering: np.ndarray,
        detections: Detections | None = None,
    ) -> np.ndarray:
        """The current frame, uint8 (MAP_SIZE, HEAD_SIZE[0] + MAP_SIZE, 3)."""
        return self._compose(ep, log, ordering, self._diag, detections)

    # ----------------------------------------------------------------- drawing
    def _px(self, xy: np.ndarray) -> tuple[int, int]:
        return int(round(self._origin[0] + self._scale * xy[0])), int(
            round(self._origin[1] - self._scale * xy[1])
        )

    def _draw_containers(
        self, top: np.ndarray, ordering: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Draw every container on the map by its (believed) class's quartile; returns which
        containers are known and which wrongly believed (all known, none wrong without a
        belief)."""
        import cv2

        quartile = _quartiles(ordering)
        positions = self.env.container_positions()
        beliefs = self._beliefs
        classes = self.env.container_classes() if beliefs is None else beliefs.field_classes()
        known = np.ones(len(classes), bool) if beliefs is None else beliefs.belief.known
        wrong = (
            np.zeros(len(classes), bool)
            if beliefs is None
            else known & ~beliefs.right(np.arange(len(classes)))
        )
        for k, (p, c) in enumerate(zip(positions, classes, strict=True)):
            if not known[k]:  # never classified: an empty ring
                cv2.circle(top, self._px(p), 4, UNKNOWN_COLOUR, 1)
                continue
            colour = (
                EMPTY_COLOUR if k in self._emptied else QUARTILE_COLOURS[quartile.get(int(c), 3)]
            )
            cv2.circle(top, self._px(p), 4, colour, -1)
            if wrong[k]:
                cv2.drawMarker(top, self._px(p), (255, 255, 255), cv2.MARKER_TILTED_CROSS, 7, 1)
        return known, wrong

    def _compose(
        self,
        ep: Episode,
        log: EpisodeLog,
        ordering: np.ndarray,
        diag: NavCommand | None,
        detections: Detections | None,
    ) -> np.ndarray:
        import cv2

        sim = self.env.sim
        head = np.ascontiguousarray(sim.render_head(*HEAD_SIZE, kind="rgb")).copy()
        if detections:
            frame = ep.frame_size or (sim.config.camera_width, sim.config.camera_height)
            for box, text in detections:
                x0, y0, x1, y1 = head_box(box, frame)
                cv2.rectangle(head, (x0, y0), (x1, y1), (255, 255, 0), 1)
                cv2.putText(
                    head,
                    text,
                    (x0, max(10, y0 - 3)),
                    cv2.FONT_HERSHEY_SIMPLEX,
                    0.35,
                    (255, 255, 0),
                    1,
                )
        top = self._map.copy()
        known, wrong = self._draw_containers(top, ordering)
        if len(self._trail) > 1:
            pts = np.array([self._px(p) for p in self._trail[-4000:]], dtype=np.int32)
            cv2.polylines(top, [pts], False, (255, 255, 255), 1)
        pose = self.env.true_pose()
        centre = self._px(pose[:2])
        cv2.circle(top, centre, 6, (30, 30, 30), -1)
        tip = self._px(pose[:2] + 0.6 * np.array([np.cos(pose[2]), np.sin(pose[2])]))
        cv2.line(top, centre, tip, (255, 255, 255), 2)
        if diag is not None:
            path = diag.path
            if path is not None and len(path) > 1:
                world = _odom_to_world(np.asarray(path), self.env.odometry_pose(), pose)
                cv2.polylines(
                    top, [np.array([self._px(p) for p in world], np.int32)], False, (0, 255, 0), 2
                )
            else:
                for force, colour in (
                    (diag.item_force, (255, 0, 255)),
                    (diag.obstacle_force, (0, 255, 255)),
                ):
                    if force is not None and np.hypot(*force) > 1e-6:
                        f = np.asarray(force, dtype=float)
                        f = f / max(np.hypot(*f), 1e-9) * min(2.0, 0.5 + np.hypot(*f))
                        cv2.arrowedLine(
                            top, centre, self._px(pose[:2] + f), colour, 2, tipLength=0.3
                        )
            target = diag.target_position
            if target is not None:
                world = _odom_to_world(np.asarray(target)[None, :], self.env.odometry_pose(), pose)[
                    0
                ]
                cv2.drawMarker(top, self._px(world), (0, 255, 0), cv2.MARKER_CROSS, 12, 2)
        _inset(top, log)
        canvas = np.zeros((MAP_SIZE, HEAD_SIZE[0] + MAP_SIZE, 3), dtype=np.uint8)
        canvas[: HEAD_SIZE[1], : HEAD_SIZE[0]] = head
        canvas[:, HEAD_SIZE[0] :] = top
        lines = [
            f"t = {self.env.time:7.1f} s",
            f"{ep.learner_config.learner} / {ep.learner_config.acs}",
            f"nav {ep.navigation.mode}",
            f"accuracy {100 * ep.last_accuracy:.1f} %",
            f"distance {log.distance_driven_m:.0f} m",
        ]
        if diag is not None:
            lines.append(f"state {diag.state}")
        spent = ep.navigator.time_in_state
        escaping, exploring = (
            spent.get(s, 0.0) for s in (CommandState.ESCAPE, CommandState.EXPLORE)
        )
        lines.append(f"escaping {escaping:.0f} s  exploring {exploring:.0f} s")
        lines.append(f"classes collected {len(self._collected)}")
        if self._beliefs is not None:
            lines.append(f"believed {int(known.sum())} containers, {int(wrong.sum())} wrong")
        if self._event is not None:
            t, n, cls, predicted = self._event
            lines.append(f"t={t:.0f}s: {n} x {ep.class_name(cls)}"[:40])
            if predicted is not None:
                lines.append(
                    f"  (predicted {ep.class_name(predicted) if predicted >= 0 else '?'})"[:40]
                )
        for i, text in enumerate(lines):
            cv2.putText(
                canvas,
                text,
                (8, HEAD_SIZE[1] + 24 + 22 * i),
                cv2.FONT_HERSHEY_SIMPLEX,
                0.5,
                (230, 230, 230),
                1,
                cv2.LINE_AA,
            )
        return canvas


class VideoRecorder(FrameComposer):
    """Collects frames of an episode and writes them to ``path`` (mp4) on :meth:`close`."""

    def __init__(
        self, path: str | os.PathLike[str], env: SimEnvironment, fps: float = 10.0
    ) -> None:
        import imageio.v2 as imageio

        self.path = Path(path)
        if self.path.suffix.lower() != ".mp4":
            raise FiascoError(f"video file must end in .mp4, got {self.path}")
        if not fps > 0:
            raise FiascoError(f"video fps must be > 0, got {fps}")
        self._file = AtomicFile(self.path)
        self._tmp = self._file.tmp
        self.fps = float(fps)
        self._next = 0  # index of the next frame's grid time (k / fps s)
        self.n_frames = 0
        try:
            self._writer = imageio.get_writer(
                self._tmp,
                format="FFMPEG",
                fps=self.fps,
                codec="libx264",
                quality=7,
                macro_block_size=8,
                pixelformat="yuv420p",
            )
            super().__init__(env)
        except BaseException:
            self.abort()
            raise

    def maybe_frame(
        self,
        ep: Episode,
        log: EpisodeLog,
        ordering: np.ndarray,
        diag: NavCommand | None = None,
        force: bool = False,
        detections: Detections | None = None,
    ) -> None:
        """Add a frame if one is due (every 1/fps simulated seconds) or ``force``."""
        now = self.env.time
        self.track()
        index = grid_index(now, 1.0 / self.fps)
        if not force and index < self._next:
            return
        self._next = index + 1
        if diag is not None:
            self._diag = diag
        self._writer.append_data(self.compose(ep, log, ordering, detections))
        self.n_frames += 1

    # ----------------------------------------------------------------- lifetime
    def close(self) -> Path:
        """Finish the file and move it into place (fsync'd,
        :class:`~fiasco_sim.storage.AtomicFile`)."""
        try:
            self._writer.close()
        except BaseException:
            self._file.discard()
            raise
        return self._file.commit()

    def abort(self) -> None:
        """Drop the partial video (the episode failed)."""
        if hasattr(self, "_writer"):
            with contextlib.suppress(Exception):
                self._writer.close()
        self._file.discard()


def _quartiles(ordering: np.ndarray) -> dict[int, int]:
    """Class -> quartile index 0..3 of an ACS ordering (most wanted first), split exactly as
    the potential-field navigator splits it (:func:`quartile_of_rank`)."""
    return {int(c): int(q) for c, q in zip(ordering, quartile_of_rank(len(ordering)), strict=True)}


def _odom_to_world(points: np.ndarray, odom: np.ndarray, true: np.ndarray) -> np.ndarray:
    """Map points from the odometry frame to the world (inverse of the navigator's view)."""
    from fiasco_sim.navigation.navigator import items_in_odometry_frame

    return items_in_odometry_frame(odom, true, points)


def _inset(img: np.ndarray, log: EpisodeLog) -> None:
    """Draw the accuracy curve so far in the map's lower-right corner."""
    import cv2

    w, h, pad = 150, 80, 8
    x0, y0 = img.shape[1] - w - pad, img.shape[0] - h - pad
    cv2.rectangle(img, (x0, y0), (x0 + w, y0 + h), (20, 20, 20), -1)
    cv2.putText(
        img, "accuracy", (x0 + 4, y0 + 12), cv2.FONT_HERSHEY_SIMPLEX, 0.35, (220, 220, 220), 1
    )
    acc = list(log.curve_accuracy)
    if len(acc) < 1:
        return
    n = max(len(acc) - 1, 1)
    pts = np.array(
        [[x0 + 4 + (w - 8) * i / n, y0 + h - 4 - (h - 20) * a] for i, a in enumerate(acc)], np.int32
    )
    if len(pts) > 1:
        cv2.polylines(img, [pts], False, (80, 220, 80), 1, cv2.LINE_AA)
    cv2.circle(img, tuple(int(v) for v in pts[-1]), 2, (80, 220, 80), -1)
