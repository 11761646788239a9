"""Steps per second of the Gymnasium environment (docs/gym.md); prints a table.

Each configuration: ``--repeats`` times, reset (timed), ``--steps`` control steps inside the
first interval (timed: steps/s), then on to the step that ends the interval (timed: the
learner update, evaluation and re-ranking it carries). Median of the repeats. Configurations:
random Box actions without and with the head camera, the potential-field policy
(``scripts/gym_field_policy.py``, its own cost included), and ``AsyncVectorEnv`` with 2 envs
(spawned, headless; steps/s counts the env-steps of both).

    FIASCO_THREADS=1 python scripts/bench_gym.py [ENV_ID] [--steps 600] [--repeats 3]
                                                 [--set KEY=VALUE ...]
"""

from __future__ import annotations

import argparse
import functools
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def _single(
    env_id: str, overrides: list[str], steps: int, repeats: int, camera, policy: str
) -> dict[str, float]:
    import gymnasium as gym

    env = gym.make(
        env_id,
        overrides=overrides,
        camera_size=camera,
        action_scale="physical" if policy == "field" else "normalized",
    )
    field = None
    if policy == "field":
        sys.path.insert(0, str(ROOT / "scripts"))
        from gym_field_policy import FieldPolicy

        field = FieldPolicy(env)
    env.action_space.seed(0)
    resets, rates, boundaries = [], [], []
    try:
        for r in range(repeats):
            t0 = time.perf_counter()
            obs, info = env.reset(seed=r)
            resets.append(time.perf_counter() - t0)
            if field is not None:
                field.reset(obs, info)

            def act(obs, info):
                return field(obs, info) if field is not None else env.action_space.sample()

            t0 = time.perf_counter()
            for _ in range(steps):
                obs, _, _, _, info = env.step(act(obs, info))
            rates.append(steps / (time.perf_counter() - t0))
            while True:
                a = act(obs, info)
                t0 = time.perf_counter()
                obs, _, terminated, _, info = env.step(a)
                dt = time.perf_counter() - t0
                if info["interval_ended"]:
                    boundaries.append(dt)
                    break
                if terminated:
                    break
    finally:
        env.close()
    return {
        "steps_s": statistics.median(rates),
        "reset_s": statistics.median(resets),
        "boundary_s": statistics.median(boundaries) if boundaries else float("nan"),
        "all_steps_s": rates,
    }


def _vector(
    env_id: str, overrides: list[str], steps: int, repeats: int, n_envs: int = 2
) -> dict[str, float]:
    import gymnasium as gym

    make = functools.partial(gym.make, f"fiasco_sim.envs:{env_id}", overrides=overrides)
    envs = gym.vector.AsyncVectorEnv([make] * n_envs, context="spawn")
    envs.action_space.seed(0)
    resets, rates = [], []
    try:
        for r in range(repeats):
            t0 = time.perf_counter()
            envs.reset(seed=[n_envs * r + k for k in range(n_envs)])
            resets.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            for _ in range(steps):
                envs.step(envs.action_space.sample())
            rates.append(n_envs * steps / (time.perf_counter() - t0))
    finally:
        envs.close()
    return {
        "steps_s": statistics.median(rates),
        "reset_s": statistics.median(resets),
        "boundary_s": float("nan"),
        "all_steps_s": rates,
    }


def main(argv: list[str] | None = None) -> int:
    import fiasco_sim.envs  # noqa: F401
    from fiasco_sim.envs import ENV_TASKS

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument(
        "env_id", nargs="?", default="fiasco/StoreProcedural-v0", choices=sorted(ENV_TASKS)
    )
    p.add_argument(
        "--steps", type=int, default=600, help="timed steps per repeat (inside the first interval)"
    )
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--camera", default="64x48", metavar="WxH", help="camera size of the camera row")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE")
    args = p.parse_args(argv)
    camera = tuple(int(v) for v in args.camera.lower().split("x"))
    rows = [
        (
            "random Box actions, no camera",
            _single(args.env_id, args.overrides, args.steps, args.repeats, None, "random"),
        ),
        (
            f"random Box actions, camera {camera[0]}x{camera[1]}",
            _single(args.env_id, args.overrides, args.steps, args.repeats, camera, "random"),
        ),
        (
            "potential-field policy, no camera",
            _single(args.env_id, args.overrides, args.steps, args.repeats, None, "field"),
        ),
        (
            "AsyncVectorEnv 2 envs, random, no camera",
            _vector(args.env_id, args.overrides, args.steps, args.repeats),
        ),
    ]
    print(
        f"{args.env_id} {' '.join(args.overrides)}; {args.steps} steps x {args.repeats} repeats; "
        f"MUJOCO_GL={os.environ.get('MUJOCO_GL')} FIASCO_THREADS={os.environ.get('FIASCO_THREADS')}"
    )
    print(
        "| configuration | steps/s (median) | steps/s (each repeat) | reset (s) | "
        "interval-end step (s) |"
    )
    print("|---|---:|---|---:|---:|")
    for name, r in rows:
        each = ", ".join(f"{v:.0f}" for v in r["all_steps_s"])
        boundary = "-" if np.isnan(r["boundary_s"]) else f"{r['boundary_s']:.2f}"
        print(f"| {name} | {r['steps_s']:.0f} | {each} | {r['reset_s']:.2f} | {boundary} |")
    print("load:", os.popen("uptime").read().strip())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
