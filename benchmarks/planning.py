"""Episodes per second of D* Lite with prediction, and D* Lite against A* from scratch.

    CROWDNAV_DATA=../shared/data python benchmarks/planning.py [--episodes 1000] [--trace 100]

One core (no joblib workers).  Prints two Markdown tables: episodes per
second of DStarLitePolicy with Perfect and Baseline on held-out episodes
(the authors' own loop managed about 10.7 episodes per second on one core),
and the expansions and planning time per step of D* Lite against an A*
search from scratch on the same obstacles.  Compare the rows of one run as
ratios; absolute numbers depend on the machine and its load.
"""

import argparse
import os
import platform
import time

from crowdnav import experiment
from crowdnav.evaluate import evaluate, summarise
from crowdnav.policies import DStarLitePolicy
from crowdnav.policies.dstar_lite import replanning_trace
from crowdnav.predictors import Baseline, Perfect


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=1000)
    parser.add_argument("--trace", type=int, default=100, help="episodes for the D*/A* table")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()

    scene = experiment.load_scene()
    episodes = experiment.held_out_episodes(scene, args.episodes, seed=args.seed)
    perfect = Perfect().fit(scene.trajectories)
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, "
          f"Python {platform.python_version()}; {len(episodes)} held-out episodes, one core")
    print()
    print("| policy | horizon | episodes/s | steps/s | delay (%) | MRP |")
    print("|---|---:|---:|---:|---:|---:|")
    for name, predictor, horizon in [("Perfect", perfect, 5), ("Perfect", perfect, 1),
                                     ("Baseline", Baseline(), 5), ("Baseline", Baseline(), 1)]:
        start = time.perf_counter()
        records = evaluate(DStarLitePolicy(predictor, horizon), scene, episodes, n_jobs=1)
        seconds = time.perf_counter() - start
        s = summarise(records)
        print(f"| D* Lite + {name} | {horizon} | {len(episodes) / seconds:.1f} | "
              f"{records['steps'].sum() / seconds:.0f} | {s['delay (%)']:.2f} | {s['MRP']} |")

    trace = replanning_trace(DStarLitePolicy(perfect), scene, episodes.head(args.trace))
    print()
    print(f"D* Lite against A* from scratch, {len(trace)} steps of {args.trace} episodes "
          "(D* Lite + Perfect, horizon 5):")
    print()
    print("| planner | mean expansions / step | mean planning ms / step |")
    print("|---|---:|---:|")
    for label, prefix in [("D* Lite (incremental)", "dstar"), ("A* (from scratch)", "astar")]:
        print(f"| {label} | {trace[f'{prefix}_expansions'].mean():.1f} | "
              f"{1000 * trace[f'{prefix}_seconds'].mean():.3f} |")
    ratio = trace["astar_expansions"].sum() / max(1, trace["dstar_expansions"].sum())
    time_ratio = trace["astar_seconds"].sum() / trace["dstar_seconds"].sum()
    print(f"\nA* from scratch expands {ratio:.1f}x as many cells and takes {time_ratio:.1f}x "
          "the planning time; both agree on the cost at every step: "
          f"{bool(trace['same_cost'].all())}")


if __name__ == "__main__":
    main()
