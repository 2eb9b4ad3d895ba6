"""Environment steps per processor-second of the ego robots' training environments:
``DummyVecEnv`` over ``EgoGridEnv(CrowdNavEnv)`` copies against ``EgoVecEnv``, which
steps the same episodes as arrays (the same transitions, tests/test_ego_vec.py).

    CROWDNAV_DATA=/path/to/data python benchmarks/vec_env.py [--envs 16] [--steps 400]

Random actions on the training pool of the RL trainer; constant-velocity forecasts for
the forecast and residual windows.  Processor time (one thread), so the rates do not
depend on what else runs on the machine as much as wall time would.  Prints a Markdown
table.
"""

import argparse
import os
import platform
import time

import numpy as np
import torch
from stable_baselines3.common.vec_env import DummyVecEnv

from crowdnav.env import CrowdNavEnv, Shaping
from crowdnav.policies import DStarLitePolicy
from crowdnav.policies.ego_grid import EgoGridEnv, EgoGridPolicy
from crowdnav.policies.ego_vec import EgoVecEnv
from crowdnav.policies.forecast_grid import ForecastEgoPolicy, ResidualPolicy
from crowdnav.predictors import ConstantVelocity
from crowdnav.predictors.precomputed import precompute, steps_for
from crowdnav.sim import load_scene
from crowdnav.training import ppo

CAP = 100


def rate(vec, steps: int, n_envs: int) -> float:
    vec.seed(0)
    vec.reset()
    actions = np.random.default_rng(0).integers(0, 9, (steps, n_envs))
    start = time.process_time()
    for a in actions:
        vec.step(a)
    return steps * n_envs / (time.process_time() - start)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--envs", type=int, default=16)
    parser.add_argument("--steps", type=int, default=400)
    args = parser.parse_args()
    torch.set_num_threads(1)
    scene = load_scene()
    pool = ppo.training_pool(scene, ppo.default_config("ego-grid"))
    table = precompute(ConstantVelocity(), scene, steps_for(pool, scene, CAP))
    shaping = Shaping(0.05, 0.97)
    robots = {
        "ego-grid (4 channels)": (EgoGridPolicy, {}),
        "ego-grid + forecasts (9 channels)": (lambda: ForecastEgoPolicy(table),
                                              {"forecasts": table}),
        "residual over D* Lite (10 channels)": (
            lambda: ResidualPolicy(table),
            {"forecasts": table, "planners": lambda: DStarLitePolicy(table)}),
    }
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, "
          f"Python {platform.python_version()}; {args.envs} environments x {args.steps} steps")
    print()
    print("| observation | DummyVecEnv of EgoGridEnv (steps/s) | EgoVecEnv (steps/s) | ratio |")
    print("|---|---:|---:|---:|")
    for name, (make, extra) in robots.items():
        def build(make=make):
            return EgoGridEnv(CrowdNavEnv(scene, pool, n_observed=1, step_cap=CAP), shaping,
                              policy=make())

        single = rate(DummyVecEnv([build] * args.envs), args.steps, args.envs)
        batch = rate(EgoVecEnv(scene, pool, args.envs, CAP, None, shaping, **extra),
                     args.steps, args.envs)
        print(f"| {name} | {single:.0f} | {batch:.0f} | {batch / single:.1f}x |")


if __name__ == "__main__":
    main()
