"""The Gymnasium environment (fiasco_sim.envs): API checks, determinism, wrappers, errors, and
the test that it is the study: the potential field driving it reproduces ``fiasco-sim run``.

Kept short with a small procedural world (6 classes), 2 intervals of 20-40 simulated seconds
and a 10 Hz control step; end-to-end ones are marked slow.
"""

from __future__ import annotations

import functools
import importlib.util
import re
from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")
torch.set_num_threads(1)
gym = pytest.importorskip("gymnasium")

import fiasco_sim.envs  # noqa: E402
from fiasco_sim.envs import DiscreteActions, FiascoEnv, override_strings  # noqa: E402
from fiasco_sim.errors import ConfigError  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SMALL = {
    "world.n_classes": 6,
    "protocol.procedural_train_per_class": 6,
    "protocol.procedural_test_per_class": 2,
    "protocol.procedural_image_size": 64,
    "sim.timestep": 0.02,
    "sim.control_period": 0.1,
    "protocol.initial_classes": 3,
    "navigation.d_far": 12.0,
    "protocol.n_intervals": 2,
    "protocol.interval_s": 20.0,
}
STORE = {**SMALL, "world.n_containers": 8}


def _field_policy_module():
    spec = importlib.util.spec_from_file_location(
        "gym_field_policy", ROOT / "scripts" / "gym_field_policy.py"
    )
    module = importlib.util.module_from_spec(spec)
    assert spec.loader is not None
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def store_env():
    env = gym.make("fiasco/StoreProcedural-v0", **STORE)
    yield env
    env.close()


def test_ids_are_registered() -> None:
    for env_id, task in fiasco_sim.envs.ENV_TASKS.items():
        assert env_id in gym.registry
        assert gym.registry[env_id].kwargs["task"] == task
        assert (ROOT / "tasks" / f"{task}.toml").is_file()


def test_check_env_passes() -> None:
    env = gym.make(
        "fiasco/StoreProcedural-v0", camera_size=(32, 24), render_mode="rgb_array", **STORE
    )
    try:
        from gymnasium.utils.env_checker import check_env

        check_env(env.unwrapped)  # with the spec set by make, so the determinism checks run
        obs, _ = env.reset(seed=0)
        frame = env.render()
        assert frame.dtype == np.uint8 and frame.shape == (480, 800, 3)  # the episode video's frame
        assert obs["camera"].shape == (24, 32, 3) and obs["camera"].dtype == np.uint8
        assert obs["camera"].std() > 0  # a real image, not a blank buffer
    finally:
        env.close()


def test_spaces_and_first_observation(store_env) -> None:
    u = store_env.unwrapped
    assert isinstance(store_env.action_space, gym.spaces.Box)
    np.testing.assert_allclose(store_env.action_space.high, [1.0, 1.0, 1.0])  # normalized
    np.testing.assert_allclose(store_env.action_space.low, [-1.0, -1.0, -1.0])
    np.testing.assert_allclose(u.action_units, [1.0, 1.0, 1.5])  # times the [sim] speed limits
    obs, info = store_env.reset(seed=0)
    assert obs in store_env.observation_space
    assert set(obs) == {"pose", "scan", "observed", "container_xy", "desire", "clock"}
    n = u.n_containers
    assert obs["observed"].shape == obs["desire"].shape == (n,) and obs["container_xy"].shape == (
        n,
        2,
    )
    assert len(u.container_names) == n == len(u.container_classes)
    # unobserved slots are zero; observed ones carry their class's quartile force
    seen = obs["observed"].astype(bool)
    assert seen.any(), "the small store puts containers within d_far of the start"
    assert np.all(obs["desire"][~seen] == 0) and np.all(obs["container_xy"][~seen] == 0)
    forces = u._agent_nav.forces
    np.testing.assert_array_equal(
        obs["desire"][seen], [forces[int(c)] for c in u.container_classes[seen]]
    )
    np.testing.assert_allclose(obs["clock"], [0.0, 20.0])
    assert info["interval"] == 0 and info["episode_seed"] == 0 and 0.0 <= info["accuracy"] <= 1.0


def _rollout(env, seed: int, actions: np.ndarray):
    obs, info = env.reset(seed=seed)
    out = [(obs, 0.0, info["accuracy"])]
    for a in actions:
        obs, reward, terminated, truncated, info = env.step(a)
        out.append((obs, reward, info["accuracy"]))
        if terminated or truncated:
            break
    return out


def test_same_seed_same_episode_and_other_seed_differs(store_env) -> None:
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, size=(60, 3)) * store_env.action_space.high
    a = _rollout(store_env, 5, actions)
    b = _rollout(store_env, 5, actions)
    for (oa, ra, acc_a), (ob, rb, acc_b) in zip(a, b, strict=True):
        for key in oa:
            np.testing.assert_array_equal(oa[key], ob[key])
        assert ra == rb and acc_a == acc_b
    assert a[-1][0]["pose"][:2].tolist() != a[0][0]["pose"][:2].tolist()  # the robot moved
    _rollout(store_env, 6, actions[:1])
    log6 = dict(store_env.unwrapped.log.examples_per_class)
    _rollout(store_env, 5, actions[:1])
    assert log6 != store_env.unwrapped.log.examples_per_class  # the initial set is the seed's


def test_unseeded_resets_follow_the_task_seed_then_np_random() -> None:
    env = FiascoEnv("store_procedural", **{**STORE, "protocol.seed": 7})
    try:
        _, info = env.reset()
        assert info["episode_seed"] == 7  # the first episode is fiasco-sim run's (protocol.seed)
        _, info2 = env.reset()
        assert info2["episode_seed"] != 7
        env.reset(seed=7)
        _, info3 = env.reset()
        assert info3["episode_seed"] == info2["episode_seed"]
    finally:
        env.close()


def test_episode_is_the_interval_protocol(store_env) -> None:
    obs, info = store_env.reset(seed=1)
    steps, ended, accs = 0, [], []
    terminated = False
    while not terminated:
        obs, reward, terminated, truncated, info = store_env.step(np.zeros(3, dtype=np.float32))
        steps += 1
        assert truncated is False and reward == 0.0  # standing still collects nothing
        if info["interval_ended"]:
            ended.append(steps)
            accs.append(info["accuracy"])
    assert ended == [200, 400]  # 2 intervals of 20 s at 10 Hz
    assert info["interval"] == 2 and obs["clock"][0] == 2
    log = store_env.unwrapped.log
    assert log.curve_x == pytest.approx([0.0, 20.0, 40.0]) and log.curve_accuracy[1:] == accs
    assert log.extra["container_collections"] == 0
    with pytest.raises(ValueError, match="episode is over"):
        store_env.step(np.zeros(3))


def test_normalized_actions_are_the_physical_ones_over_the_speed_limits(store_env) -> None:
    """The default [-1, 1] box is scaled in the env: 0.5 of the turn limit (1.5 rad/s) moves the
    robot as 0.75 rad/s does in the physical box (the navigator's units,
    action_scale="physical")."""
    physical = FiascoEnv("store_procedural", action_scale="physical", **STORE)
    try:
        np.testing.assert_allclose(physical.action_space.high, [1.0, 1.0, 1.5])
        a, _ = store_env.reset(seed=0)
        b, _ = physical.reset(seed=0)
        for _ in range(5):
            a, *_ = store_env.step(np.array([0.4, -0.2, 0.5]))
            b, *_ = physical.step(np.array([0.4, -0.2, 0.75]))
        np.testing.assert_array_equal(a["pose"], b["pose"])
        a, *_ = store_env.step(np.array([0.0, 0.0, 7.0]))  # clipped to 1, i.e. 1.5 rad/s
        b, *_ = physical.step(np.array([0.0, 0.0, 1.5]))
        np.testing.assert_array_equal(a["pose"], b["pose"])
    finally:
        physical.close()


def test_discrete_wrapper_moves_and_turns(store_env) -> None:
    env = DiscreteActions(store_env, speed=0.5)
    assert env.action_space == gym.spaces.Discrete(7) and env.names[1] == "forward"
    obs0, _ = env.reset(seed=0)
    for _ in range(10):
        obs, *_ = env.step(1)  # forward 0.5 m/s for 1 s
    yaw = obs0["pose"][2]
    moved = obs["pose"][:2] - obs0["pose"][:2]
    assert 0.3 < moved @ [np.cos(yaw), np.sin(yaw)] < 0.6
    for _ in range(10):
        obs2, *_ = env.step(5)  # turn left 0.75 rad/s for 1 s
    assert 0.3 < obs2["pose"][2] - obs["pose"][2] <= 0.75 + 1e-6  # at most the commanded rate
    for _ in range(10):
        obs3, *_ = env.step(6)  # turn right
    assert obs3["pose"][2] < obs2["pose"][2] - 0.3
    with pytest.raises(ConfigError):
        env.step(7)


def test_override_forms() -> None:
    assert override_strings({"protocol": {"n_intervals": 2}}) == ["protocol.n_intervals=2"]
    assert override_strings(protocol__n_intervals=2, **{"sim.timestep": 0.02}) == [
        "protocol.n_intervals=2",
        "sim.timestep=0.02",
    ]
    assert override_strings(
        ["navigation.mode=astar"], **{"protocol.source": "camera", "world.start": [1, 2.5, 0]}
    ) == ["navigation.mode=astar", 'protocol.source="camera"', "world.start=[1, 2.5, 0]"]


@pytest.mark.parametrize(
    "kwargs, pattern",
    [
        ({"protocol.no_such_key": 1}, "no_such_key"),
        ({"protocol.n_intervals": 0}, "n_intervals"),
        ({"protocol__n_intervals": "many"}, "n_intervals"),
        ({"bogus": 1}, "unknown FiascoEnv argument 'bogus'"),
        ({"protocol.protocol": "request"}, "interval protocol"),
        ({"camera_size": (4, 4)}, "camera_size"),
        ({"render_mode": "ansi"}, "render_mode"),
        ({"action_scale": "metric"}, "action_scale"),
    ],
)
def test_bad_arguments_are_one_line_errors(kwargs, pattern) -> None:
    with pytest.raises(ConfigError, match=pattern) as err:
        gym.make("fiasco/StoreProcedural-v0", **kwargs)
    assert "\n" not in str(err.value)


def _compare_with_run(env, seed: int, task: str, overrides: dict) -> tuple[float, dict]:
    from fiasco_sim.experiment.runner import resolve, run_episode

    module = _field_policy_module()
    total, steps, log = module.run_policy_episode(env, seed)
    record = run_episode(resolve(task, [*override_strings(overrides), f"protocol.seed={seed}"]))
    got, want = module.study_part(module.log_record(log, seed)), module.study_part(record)
    assert got == want
    assert record["extra"]["container_collections"] > 0  # the comparison is about something
    return total, record


@pytest.mark.slow
def test_field_policy_reproduces_fiasco_sim_run() -> None:
    """The study's navigator driving the env through its public API gives fiasco-sim run's
    collections, curve and examples for the same seed, on a fresh env and after a reset."""
    over = {**STORE, "protocol.interval_s": 40.0}
    env = gym.make(
        "fiasco/StoreProcedural-v0", action_scale="physical", **over
    )  # the navigator's m/s, rad/s
    try:
        _compare_with_run(env, 3, "store_procedural", over)
        _compare_with_run(env, 4, "store_procedural", over)  # the same env, reset to another seed
    finally:
        env.close()


@pytest.mark.slow
def test_reward_is_acs_weighted_examples() -> None:
    """With every class at force -20 (``attract_only``) each collected example is worth 1."""
    over = {**SMALL, "protocol.interval_s": 40.0, "navigation.force_table": "attract_only"}
    env = FiascoEnv("lab_procedural", action_scale="physical", **over)  # FieldPolicy's m/s, rad/s
    try:
        total, record = _compare_with_run(env, 2, "lab_procedural", over)
        collected = sum(record["examples_per_class"].values()) - record["extra"]["initial_examples"]
        assert collected > 0 and total == pytest.approx(collected)
    finally:
        env.close()


@pytest.mark.slow
def test_async_vector_env_two_envs_headless() -> None:
    make = functools.partial(
        gym.make, "fiasco_sim.envs:fiasco/StoreProcedural-v0", camera_size=(32, 24), **STORE
    )
    envs = gym.vector.AsyncVectorEnv([make, make], context="spawn")
    try:
        obs, info = envs.reset(seed=[1, 2])
        assert obs["pose"].shape == (2, 3) and obs["camera"].shape == (2, 24, 32, 3)
        assert list(info["episode_seed"]) == [1, 2]
        actions = np.tile(np.array([[0.5, 0.0, 0.3]], dtype=np.float32), (2, 1))
        for _ in range(5):
            obs, reward, terminated, truncated, info = envs.step(actions)
        assert reward.shape == (2,) and not terminated.any()
        assert np.all(np.hypot(*obs["pose"][:, :2].T) > 0.1)  # both robots drove
    finally:
        envs.close()


def _readme_example() -> str:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    section = text.split("## Use as a Gymnasium environment", 1)[1]
    match = re.search(r"```python\n(.*?)```", section, re.S)
    assert match, "the README section has a python example"
    return match.group(1)


def test_readme_example_is_short() -> None:
    lines = [line for line in _readme_example().splitlines() if line.strip()]
    assert 5 <= len(lines) <= 14


@pytest.mark.slow
def test_readme_example_runs_as_written(capsys) -> None:
    exec(compile(_readme_example(), "README.md", "exec"), {"__name__": "__readme__"})
    out = capsys.readouterr().out
    assert re.search(r"return -?[\d.]+, accuracy [\d.]+ after 2 intervals", out), out
