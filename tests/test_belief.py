"""The perceived field's fusion and placement on plain arrays (no MuJoCo)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fiasco_sim.errors import FiascoError
from fiasco_sim.perception.belief import UNKNOWN, UNSEEN, ContainerBelief, associate
from fiasco_sim.perception.novelty import nearest_centroid_distance
from fiasco_sim.perception.placement import back_project, box_depths, focal_length


def test_associate_takes_the_container_of_the_nearest_slot_within_the_gate() -> None:
    slots = np.array([[0.0, 0.0], [0.2, 0.0], [5.0, 5.0]])
    owner = np.array([3, 4, 7])
    points = np.array([[0.05, 0.0], [0.16, 0.01], [5.2, 5.1], [2.0, 2.0], [np.nan, np.nan]])
    assert associate(points, slots, owner, gate=0.3).tolist() == [3, 4, 7, -1, -1]
    assert associate(np.zeros((0, 2)), slots, owner, 0.3).shape == (0,)


def test_belief_votes_over_its_views_and_follows_the_learner() -> None:
    b = ContainerBelief(3, max_views=3, new_view_distance=1.0)
    assert b.known.tolist() == [False, False, False]
    here = np.zeros(2)
    for label in (5, 5, 7):
        b.add_view(1, np.full(4, label, np.float32), here, label)
    assert b.believed[1] == 5 and b.confidence[1] == pytest.approx(2 / 3)
    assert b.known.tolist() == [False, True, False]
    # a tie goes to the newest view's class
    b2 = ContainerBelief(1, max_views=4)
    b2.add_view(0, np.zeros(2), here, 2)
    b2.add_view(0, np.zeros(2), here, 9)
    assert b2.believed[0] == 9
    # the oldest view goes once max_views are kept: 5, 7, 7 -> 7
    b.add_view(1, np.full(4, 7, np.float32), here, 7)
    assert b.n_views(1) == 3 and b.believed[1] == 7
    # re-predicting with a new learner changes the belief: the learner reads the features
    n = b.reclassify(lambda X: X[:, 0].astype(int) + 100)
    assert n == 3 and b.believed[1] == 107
    with pytest.raises(FiascoError):
        b.reclassify(lambda X: np.zeros(1, int))


def test_a_container_whose_views_are_mostly_novel_is_believed_unseen() -> None:
    here = np.zeros(2)
    b = ContainerBelief(3, max_views=3)
    for novel in (True, True, False):  # 2 of 3 novel: some class not learned
        b.add_view(0, np.zeros(2), here, 4, novel=novel)
    assert b.believed[0] == UNSEEN and b.confidence[0] == pytest.approx(2 / 3)
    assert b.known[0] and b.unseen.tolist() == [True, False, False]
    for label, novel in (
        (4, False),
        (4, False),
        (9, True),
    ):  # 1 of 3 novel: the vote of the known views
        b.add_view(1, np.zeros(2), here, label, novel=novel)
    assert b.believed[1] == 4 and not b.unseen[1] and b.confidence[1] == 1.0
    b.add_view(2, np.zeros(2), here, 4, novel=False)  # half novel is not "mostly"
    b.add_view(2, np.zeros(2), here, 7, novel=True)
    assert b.believed[2] == 4
    # the novelty is re-tested with the learner: learned now, the container is believed its class
    assert b.reclassify(lambda X: np.full(len(X), 4), lambda X: np.zeros(len(X), bool)) == 8
    assert b.believed.tolist() == [4, 4, 4]
    assert b.reclassify(lambda X: np.full(len(X), 4), lambda X: np.ones(len(X), bool)) == 8
    assert b.believed.tolist() == [UNSEEN] * 3
    with pytest.raises(FiascoError):
        b.reclassify(lambda X: np.full(len(X), 4), lambda X: np.ones(1, bool))
    assert ContainerBelief(1).believed[0] == UNKNOWN


def test_nearest_centroid_distance() -> None:
    C = np.array([[0.0, 0.0], [10.0, 0.0]])
    X = np.array([[3.0, 4.0], [10.0, 1.0], [100.0, 0.0]])
    assert nearest_centroid_distance(X, C) == pytest.approx([5.0, 1.0, 90.0])
    assert np.isinf(nearest_centroid_distance(X, np.zeros((0, 2)))).all()
    assert nearest_centroid_distance(np.zeros((0, 2)), C).shape == (0,)
    with pytest.raises(FiascoError):
        nearest_centroid_distance(np.zeros((1, 3)), C)


def test_belief_wants_views_until_full_then_only_from_new_places() -> None:
    b = ContainerBelief(1, max_views=2, new_view_distance=1.0)
    assert b.wants_view(0, np.zeros(2))
    b.add_view(0, np.zeros(2), np.array([0.0, 0.0]), 1)
    b.add_view(0, np.zeros(2), np.array([0.5, 0.0]), 1)
    assert not b.wants_view(0, np.array([0.9, 0.0]))
    assert b.wants_view(0, np.array([1.6, 0.0]))


def test_stock_is_believed_as_last_seen_and_known_empty_once_collected() -> None:
    b = ContainerBelief(2)
    assert not b.stocked.any() and np.isneginf(b.last_seen).all()
    b.seen(0, True, 3.5)
    assert b.stocked[0] and b.last_seen[0] == 3.5
    b.emptied(0)
    assert not b.stocked[0]
    b.seen(0, True, 9.0)  # restocked, seen again
    assert b.stocked[0]


def test_back_projection_recovers_a_point_in_front_of_a_turned_camera() -> None:
    h, w, fovy = 240, 320, 60.0
    f = focal_length(h, fovy)
    assert f == pytest.approx(120 / math.tan(math.radians(30)))
    # camera at (1, 2, 1.2) looking along world +x (camera -z = world +x), image x = world -y, y =
    # world z
    rot = np.array([[0.0, 0.0, -1.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    target = np.array([4.0, 1.5, 0.9])  # 3 m ahead, 0.5 m right, 0.3 m below the camera
    pos = np.array([1.0, 2.0, 1.2])
    local = rot.T @ (target - pos)
    z = -local[2]
    u, v = w / 2 + f * local[0] / z, h / 2 - f * local[1] / z
    depth = np.full((h, w), 50.0, np.float32)  # the far plane: no surface
    depth[int(v) - 6 : int(v) + 6, int(u) - 6 : int(u) + 6] = z
    boxes = [(u - 4, v - 4, u + 4, v + 4), (10, 10, 20, 20)]
    points, ok = back_project(boxes, depth, fovy, pos, rot, max_depth=30.0)
    assert ok.tolist() == [True, False]
    assert points[0] == pytest.approx(target, abs=1e-6)
    # the item's front surface: the low quantile of the central depths, not the wall behind it
    depth[int(v) - 6 : int(v) + 6, int(u)] = 20.0
    assert box_depths([boxes[0]], depth, 30.0)[0] == pytest.approx(z)
