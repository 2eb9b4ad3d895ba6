"""Episodes per second of D* Lite with prediction: crowdnav's evaluator against
plain-loop references, and D* Lite against A* from scratch.

    CROWDNAV_DATA=/path/to/data python benchmarks/planning.py \
        [--authors 975] [--episodes 1000] [--trace 100]

Everything on one core (no joblib workers), in one run.  Three Markdown tables:

1. On the first ``--authors`` of the authors' 975 episodes (default all) (horizon 1, open
   grid): crowdnav's ``evaluate`` with D* Lite + Perfect (forecasts
   precomputed, and asked every step), against two plain Python loops --
   the authors' own robot and planner (``crowdnav.authors.replay_robot``,
   their "cuddly" robot: perfect next-step obstacles in its 8-neighbourhood),
   and ``plain_loop.py``, crowdnav's protocol written with dicts and sets and
   the same planner, whose records must equal the evaluator's.  Set-up (data
   tables, forecasts) is timed with each.
2. Episodes per second of D* Lite with Perfect and Baseline on held-out
   episodes, horizons 5 and 1, forecasts precomputed (their time included).
3. Expansions and planning time per step of D* Lite against an A* search from
   scratch on the same obstacles.

Compare the rows of one run as ratios; absolute numbers depend on the machine
and its load.
"""

import argparse
import os
import platform
import sys
import time
from pathlib import Path

import pandas as pd

from crowdnav import experiment
from crowdnav.evaluate import evaluate, summarise
from crowdnav.policies import DStarLitePolicy
from crowdnav.policies.dstar_lite import replanning_trace
from crowdnav.predictors import Baseline, Perfect, precompute
from crowdnav.predictors.precomputed import steps_for
from crowdnav.sim import DEFAULT_STEP_CAP

sys.path.insert(0, str(Path(__file__).parent))
import plain_loop  # noqa: E402


def timed(work):
    start = time.perf_counter()
    out = work()
    return out, time.perf_counter() - start


def best_of(repeat, runs):
    """Run each of ``runs`` (name -> function) ``repeat`` times, interleaved, so
    that a burst of load elsewhere on the machine hits them alike; the last
    result and the best time of each."""
    out, best = {}, {}
    for _ in range(repeat):
        for name, work in runs.items():
            out[name], seconds = timed(work)
            best[name] = min(best.get(name, seconds), seconds)
    return out, best


def against_plain_loops(scene, perfect, n, repeat):
    from crowdnav import authors

    episodes = experiment.episodes_by_name("authors", scene, n, 0)
    walkable = episodes.walkable_for(scene)
    steps = steps_for(episodes, scene, DEFAULT_STEP_CAP)
    # Set-ups once each: the authors' crowd is cached after its first load.
    setup = {}
    forecasts, setup["precompute"] = timed(lambda: precompute(perfect, scene, steps))
    _, setup["authors"] = timed(authors.load_crowd)
    (people, ahead), setup["plain"] = timed(lambda: plain_loop.tables(scene, forecasts))
    runs = {
        "ours": lambda: evaluate(DStarLitePolicy(forecasts, 1), scene, episodes),
        "asked": lambda: evaluate(DStarLitePolicy(perfect, 1), scene, episodes),
        "plain": lambda: plain_loop.run(scene, episodes, walkable, people, ahead, 1),
        "authors": lambda: authors.replay_robot("cuddly", 1.0, 0, episodes=range(n),
                                                split=False),
    }
    out, loop = best_of(repeat, runs)
    ours = out["ours"]
    same = (pd.DataFrame(out["plain"], columns=ours.columns).equals(ours)
            and out["asked"].equals(ours))
    rows = [
        ("crowdnav `evaluate`, D* Lite + Perfect, forecasts precomputed", "ours",
         setup["precompute"]),
        ("crowdnav `evaluate`, D* Lite + Perfect asked every step", "asked", 0.0),
        ("plain loop of crowdnav's protocol (`plain_loop.py`, same planner)", "plain",
         setup["precompute"] + setup["plain"]),
        ("the authors' robot and D* Lite (`crowdnav.authors`, cuddly)", "authors",
         setup["authors"]),
    ]
    print(f"The first {n} of the authors' episodes, horizon 1, open grid, best of {repeat} "
          "interleaved runs; records of crowdnav and of the plain loop of its protocol "
          f"identical: {same}")
    print()
    print("| run | set-up (s) | episodes (s) | episodes/s (episodes only) | "
          "crowdnav's speed-up, episodes only | with set-up |")
    print("|---|---:|---:|---:|---:|---:|")
    base, base_total = loop["ours"], loop["ours"] + setup["precompute"]
    for label, key, setup_seconds in rows:
        print(f"| {label} | {setup_seconds:.2f} | {loop[key]:.2f} | {n / loop[key]:.1f} | "
              f"{loop[key] / base:.1f}x | {(loop[key] + setup_seconds) / base_total:.1f}x |")
    print()
    print("The speed-up is the row's time over crowdnav's (first row); the set-up is "
          "precomputing the forecasts (crowdnav; the plain loop also turns them into sets) "
          "or loading the authors' crowd.")


def held_out_rates(scene, perfect, n, seed):
    episodes = experiment.held_out_episodes(scene, n, seed=seed)
    steps = steps_for(episodes, scene, DEFAULT_STEP_CAP)
    print()
    print(f"{len(episodes)} held-out episodes, forecasts precomputed as the notebooks do "
          "(their time included):")
    print()
    print("| policy | horizon | episodes/s | steps/s | delay (%) | MRP |")
    print("|---|---:|---:|---:|---:|---:|")
    tables = {}
    for name, predictor in [("Perfect", perfect), ("Baseline", Baseline())]:
        tables[name], setup = timed(lambda p=predictor: precompute(p, scene, steps))
        for horizon in (5, 1):
            policy = DStarLitePolicy(tables[name], horizon)
            records, seconds = timed(lambda p=policy: evaluate(p, scene, episodes, n_jobs=1))
            seconds += setup
            s = summarise(records)
            print(f"| D* Lite + {name} | {horizon} | {len(episodes) / seconds:.1f} | "
                  f"{records['steps'].sum() / seconds:.0f} | {s['delay (%)']:.2f} | "
                  f"{s['MRP']} |")
    return episodes


def dstar_against_astar(scene, perfect, episodes):
    trace = replanning_trace(DStarLitePolicy(perfect), scene, episodes)
    print()
    print(f"D* Lite against A* from scratch, {len(trace)} steps of {len(episodes)} episodes "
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


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--authors", type=int, default=975, help="authors' episodes, table 1")
    parser.add_argument("--episodes", type=int, default=1000, help="held-out episodes, table 2")
    parser.add_argument("--trace", type=int, default=100, help="episodes for the D*/A* table")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--repeat", type=int, default=3, help="best of, for table 1")
    args = parser.parse_args()

    scene = experiment.load_scene()
    perfect = Perfect().fit(scene.trajectories)
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, "
          f"Python {platform.python_version()}; one core")
    print()
    if args.authors:
        against_plain_loops(scene, perfect, args.authors, args.repeat)
    episodes = held_out_rates(scene, perfect, args.episodes, args.seed) if args.episodes else None
    if args.trace:
        episodes = episodes or experiment.held_out_episodes(scene, args.trace, seed=args.seed)
        dstar_against_astar(scene, perfect, episodes.head(args.trace))


if __name__ == "__main__":
    main()
