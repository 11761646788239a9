"""The one robot interface (``contracts.Robot``): ``RobotSim`` and the protocols'
``SimEnvironment`` both fit it and drive a navigation leg the same way."""

from __future__ import annotations

import numpy as np
import pytest

from fiasco_sim.contracts import Robot
from fiasco_sim.navigation.config import NavigationConfig
from fiasco_sim.navigation.episode import LegOutcome, navigate_to, scan_turn
from fiasco_sim.navigation.registry import make_navigator
from fiasco_sim.sim import RobotSim
from fiasco_sim.sim.calibration_scene import calibration_scene

GOAL = (1.5, 0.5)  # free floor of the calibration room (the table stands at x = -2)


@pytest.fixture(scope="module")
def scene():
    return calibration_scene()


def _leg(robot: Robot) -> LegOutcome:
    nav = make_navigator(NavigationConfig(), np.random.default_rng(0))
    nav.set_ordering([0])
    nav.reset(robot.odometry_pose(), robot.time)
    return navigate_to(robot, nav, 0, np.array(GOAL), 0, max_time=20.0, reach=0.3)


def test_robot_sim_and_environment_are_robots(scene) -> None:
    from fiasco_sim.experiment.environment import SimEnvironment

    with RobotSim(scene, seed=0) as sim:
        assert isinstance(sim, Robot)
        assert isinstance(SimEnvironment(sim), Robot)
    assert not isinstance(object(), Robot)


def test_both_drive_a_navigation_leg_alike(scene) -> None:
    """The same leg on a bare ``RobotSim`` and on a ``SimEnvironment`` wrapping a twin (same
    seed): the robot reaches the goal, and both outcomes and end poses are the same."""
    from fiasco_sim.experiment.environment import SimEnvironment

    with RobotSim(scene, seed=0) as bare, RobotSim(scene, seed=0) as wrapped:
        env = SimEnvironment(wrapped)
        outcomes = []
        for robot in (bare, env):
            robot.reset()
            start = robot.true_pose()
            leg = _leg(robot)
            assert leg.believed_arrival  # within reach (0.3 m, true distance) in time
            assert leg.true_distance <= 0.4
            assert leg.time > 0.0 and leg.distance_driven > 1.0
            assert np.hypot(*(robot.true_pose()[:2] - start[:2])) > 1.0
            turn = scan_turn(robot, 1.5)
            assert len(turn.scans) > 3
            outcomes.append((leg, robot.true_pose(), robot.odometry_pose(), robot.time))
        (leg_a, true_a, odom_a, t_a), (leg_b, true_b, odom_b, t_b) = outcomes
        assert leg_a == leg_b
        np.testing.assert_array_equal(true_a, true_b)
        np.testing.assert_array_equal(odom_a, odom_b)
        assert t_a == t_b
