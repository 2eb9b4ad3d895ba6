"""What precomputing the forecasts saves: D* Lite with a predictor asked in every
episode against the same predictor asked once per step.

    CROWDNAV_DATA=/path/to/data python benchmarks/precompute.py [--episodes 200] [--n-jobs 2]

Needs notebook 03's random forest (``crowdnav reproduce --only 03``).  Prints
a Markdown table: seconds for the same held-out episodes with each predictor
called directly, and with ``precompute`` (its own time included), and
whether the records are identical.  Compare the rows of one run as ratios.
"""

import argparse
import os
import platform
import time

from crowdnav import experiment
from crowdnav.evaluate import evaluate
from crowdnav.policies import DStarLitePolicy
from crowdnav.predictors import ConstantVelocity, RandomForest, precompute
from crowdnav.predictors.precomputed import steps_for
from crowdnav.sim import DEFAULT_STEP_CAP


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=200)
    parser.add_argument("--n-jobs", type=int, default=2)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()

    scene = experiment.load_scene()
    episodes = experiment.held_out_episodes(scene, args.episodes, seed=args.seed)
    steps = steps_for(episodes, scene, DEFAULT_STEP_CAP)
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, "
          f"Python {platform.python_version()}; {len(episodes)} held-out episodes, "
          f"{args.n_jobs} workers, {len(steps)} steps to precompute")
    print()
    print("| predictor | asked every episode (s) | precompute (s) | then episodes (s) "
          "| speed-up | same records |")
    print("|---|---:|---:|---:|---:|---|")
    forest = RandomForest.load(experiment.forest_path("time split"))
    for name, predictor in [("ConstantVelocity", ConstantVelocity()), ("RandomForest", forest)]:
        start = time.perf_counter()
        direct = evaluate(DStarLitePolicy(predictor), scene, episodes, n_jobs=args.n_jobs)
        direct_s = time.perf_counter() - start
        start = time.perf_counter()
        table = precompute(predictor, scene, steps)
        table_s = time.perf_counter() - start
        start = time.perf_counter()
        looked_up = evaluate(DStarLitePolicy(table), scene, episodes, n_jobs=args.n_jobs)
        run_s = time.perf_counter() - start
        print(f"| {name} | {direct_s:.1f} | {table_s:.1f} | {run_s:.1f} | "
              f"{direct_s / (table_s + run_s):.1f}x | {direct.equals(looked_up)} |")


if __name__ == "__main__":
    main()
