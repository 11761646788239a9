"""Random agents in the Gymnasium environment: uniform Box actions, or the discrete wrapper.

    python scripts/gym_random_policy.py --episodes 2 --set protocol.n_intervals=2
    python scripts/gym_random_policy.py fiasco/LabGrocery-v0 --discrete --camera 64x48

Prints one line per episode: return, steps, collections, final accuracy and steps per second.
The actions come from the action space seeded with ``--seed``, so a run is reproducible.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def main(argv: list[str] | None = None) -> int:
    import gymnasium as gym

    import fiasco_sim.envs  # noqa: F401  (registers the ids)
    from fiasco_sim.envs import ENV_TASKS, DiscreteActions
    from fiasco_sim.errors import FiascoError

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument(
        "env_id", nargs="?", default="fiasco/StoreProcedural-v0", choices=sorted(ENV_TASKS)
    )
    p.add_argument("--episodes", type=int, default=1)
    p.add_argument(
        "--seed", type=int, default=0, help="seed of the first episode and of the actions"
    )
    p.add_argument(
        "--discrete", action="store_true", help="Discrete(7) actions (DiscreteActions wrapper)"
    )
    p.add_argument(
        "--camera", default=None, metavar="WxH", help="add the head camera to the observation"
    )
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE")
    args = p.parse_args(argv)
    try:
        camera = (
            None if args.camera is None else tuple(int(v) for v in args.camera.lower().split("x"))
        )
        env = gym.make(args.env_id, overrides=args.overrides, camera_size=camera)
    except (FiascoError, ValueError) as exc:
        print(f"gym_random_policy: error: {exc}", file=sys.stderr)
        return 2
    if args.discrete:
        env = DiscreteActions(env)
    env.action_space.seed(args.seed)
    try:
        for episode in range(args.episodes):
            obs, info = env.reset(seed=args.seed + episode)
            total, steps, done = 0.0, 0, False
            start = time.perf_counter()
            while not done:
                obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
                total += float(reward)
                steps += 1
                done = terminated or truncated
            wall = time.perf_counter() - start
            log = env.unwrapped.log
            print(
                f"episode {episode} (seed {info['episode_seed']}): return {total:.2f}, "
                f"{steps} steps, "
                f"collections {log.extra['container_collections']}, "
                f"final accuracy {info['accuracy']:.3f}, "
                f"{steps / wall:.0f} steps/s"
            )
    finally:
        env.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
