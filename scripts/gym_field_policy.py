"""The study's potential-field navigator as a policy of the Gymnasium environment.

The navigator is the task's ``navigation.mode`` (the potential field unless a ``--set
navigation.mode=astar|ompl|hybrid`` says otherwise); every mode reproduces its run.

The policy sees only what the environment publishes: the observation (odometry pose, range
scan, the observed containers' positions and ACS desire), ``info["time"]`` and
``info["episode_seed"]``, and the documented attributes ``navigation_config``,
``prior_map()`` and ``scan_angles`` of ``env.unwrapped``. Its navigator draws from the stream
the study's navigator draws from (``derive_rng(seed, "episode", "navigation")``), so an episode
of this policy must reproduce ``fiasco-sim run``'s collections and curve for the same task,
overrides and seed; ``--compare`` runs both and says whether they match.

    ENV_ID=fiasco/LabGrocery-v0
    python scripts/gym_field_policy.py $ENV_ID --seed 2 --set protocol.n_intervals=2 --compare
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

#: The record entries an env episode and ``fiasco-sim run`` must share (no timings, no
#: navigator diagnostics: the env's navigator is the agent's).
COMPARED = (
    "curve",
    "updates",
    "examples_per_class",
    "distance_driven_m",
    "collisions",
    "sim_time_s",
)
COMPARED_EXTRA = (
    "container_collections",
    "containers_visited",
    "classes_collected",
    "examples_offered",
    "containers_stocked",
    "initial_examples",
    "initial_classes",
)


class FieldPolicy:
    """``policy(obs, info) -> action``; call :meth:`reset` after every ``env.reset``. The actions
    are the navigator's commands in m/s and rad/s: the env needs ``action_scale="physical"``."""

    def __init__(self, env: Any) -> None:
        self.env = env.unwrapped
        if self.env.action_scale != "physical":
            raise ValueError("FieldPolicy drives an env made with action_scale='physical'")
        self.nav: Any = None

    def reset(self, obs: dict[str, np.ndarray], info: dict[str, Any]) -> None:
        from fiasco_sim.navigation.registry import make_navigator
        from fiasco_sim.seeding import derive_rng

        u = self.env
        self.nav = make_navigator(
            u.navigation_config,
            derive_rng(int(info["episode_seed"]), "episode", "navigation"),
            prior_map=u.prior_map(),
        )
        self.nav.reset(obs["pose"], float(info["time"]))

    def __call__(self, obs: dict[str, np.ndarray], info: dict[str, Any]) -> np.ndarray:
        from fiasco_sim.navigation.navigator import Observation

        ids = np.flatnonzero(obs["observed"])
        # container ids stand in for classes: each observed container pulls with its desire
        self.nav.forces = {int(k): float(obs["desire"][k]) for k in ids}
        o = Observation(
            float(info["time"]),
            obs["pose"],
            obs["scan"],
            self.env.scan_angles,
            obs["container_xy"][ids],
            ids,
            ids,
        )
        cmd = self.nav.step(o)
        return np.array([cmd.vx, cmd.vy, cmd.wz], dtype=np.float64)


def run_policy_episode(env: Any, seed: int | None = None) -> tuple[float, int, Any]:
    """One episode of :class:`FieldPolicy`: (return, steps, the env's episode log)."""
    policy = FieldPolicy(env)
    obs, info = env.reset(seed=seed)
    policy.reset(obs, info)
    total, steps, done = 0.0, 0, False
    while not done:
        obs, reward, terminated, truncated, info = env.step(policy(obs, info))
        total += float(reward)
        steps += 1
        done = terminated or truncated
    return total, steps, env.unwrapped.log


def study_part(record: dict[str, Any]) -> dict[str, Any]:
    """The entries of a record (or of an env log's record) that :data:`COMPARED` names."""
    out = {k: record[k] for k in COMPARED}
    out["extra"] = {k: record["extra"].get(k) for k in COMPARED_EXTRA}
    return out


def log_record(log: Any, seed: int) -> dict[str, Any]:
    """An env episode's log as a record (labels, config and environment left empty)."""
    import json

    rec = log.to_record(task="", seed=seed, labels={}, config={}, environment={}, wall_time_s=0.0)
    return json.loads(json.dumps(rec))


def main(argv: list[str] | None = None) -> int:
    import gymnasium as gym

    import fiasco_sim.envs  # noqa: F401  (registers the ids)
    from fiasco_sim.envs import ENV_TASKS

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument(
        "env_id", nargs="?", default="fiasco/StoreProcedural-v0", choices=sorted(ENV_TASKS)
    )
    p.add_argument("--seed", type=int, default=None, help="run seed (default: the task's)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE")
    p.add_argument("--compare", action="store_true", help="also run fiasco-sim run and compare")
    args = p.parse_args(argv)
    env = gym.make(args.env_id, overrides=args.overrides, action_scale="physical")
    try:
        start = time.perf_counter()
        total, steps, log = run_policy_episode(env, args.seed)
        wall = time.perf_counter() - start
        seed = env.unwrapped.episode_seed
    finally:
        env.close()
    print(
        f"{args.env_id} seed {seed}: return {total:.2f} in {steps} steps "
        f"({steps / wall:.0f} steps/s), "
        f"collections {log.extra['container_collections']}, "
        f"final accuracy {log.curve_accuracy[-1]:.3f}"
    )
    if not args.compare:
        return 0
    from fiasco_sim.experiment.runner import resolve, run_episode

    overrides = [*args.overrides, f"protocol.seed={seed}"]
    record = run_episode(resolve(ENV_TASKS[args.env_id], overrides))
    same = study_part(record) == study_part(log_record(log, seed))
    print(
        f"fiasco-sim run: collections {record['extra']['container_collections']}, final accuracy "
        f"{record['final_accuracy']:.3f}; curve and collections {'MATCH' if same else 'DIFFER'}"
    )
    return 0 if same else 1


if __name__ == "__main__":
    raise SystemExit(main())
