"""Episodes per second of D* Lite with prediction: crowdnav's evaluator against
plain-loop references, and D* Lite against A* from scratch.

    CROWDNAV_DATA=/path/to/data python benchmarks/planning.py \
        [--authors 300] [--episodes 1000] [--trace 100]

Everything on one core (no joblib workers), in one run.  Three Markdown tables:

1. On the first ``--authors`` of the authors' 975 episodes (default 300) (horizon 1,
   open grid): crowdnav's ``evaluate`` with D* Lite + Perfect as a user calls it
   (a fitted predictor; the evaluator builds the forecast table itself), with
   the table built by hand, on a table built before, and with the predictor
   asked at every step; against two plain Python loops -- the authors' own
   robot and planner (``crowdnav.authors.replay_robot`` with their readable
   D* Lite, ``planner=AuthorsDStar``, their "cuddly" robot: perfect
   next-step obstacles in its 8-neighbourhood; the compiled planner the
   authors' loop now runs is timed beside it), and
   ``plain_loop.py``, crowdnav's protocol written with dicts and sets and the
   same planner, whose records must equal the evaluator's.  Set-up (data
   tables, forecasts) is counted with each; the ratio to the authors' loop
   is printed.
2. Episodes per second of D* Lite with Perfect and Baseline on held-out
   episodes, horizons 5 and 1, ``evaluate`` as called (its table included).
3. Expansions and planning time per step of D* Lite against an A* search from
   scratch on the same obstacles.

Compare the rows of one run as ratios; absolute numbers depend on the machine
and its load.
"""

import argparse
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd

from crowdnav import experiment
from crowdnav.authors.dstar import AuthorsDStar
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


FIRST_CALL = """
import sys, time
from crowdnav import experiment
from crowdnav.evaluate import evaluate
from crowdnav.policies import DStarLitePolicy
from crowdnav.predictors import Perfect
scene = experiment.load_scene()
episodes = experiment.episodes_by_name("authors", scene, int(sys.argv[1]), 0)
start = time.perf_counter()
evaluate(DStarLitePolicy(Perfect().fit(scene.trajectories), horizon=1), scene, episodes, n_jobs=1)
print(time.perf_counter() - start)
"""


def first_call_seconds(n: int) -> float:
    """The call's seconds in a fresh Python process (its imports and data loading not
    counted): what a user's first evaluation costs."""
    out = subprocess.run([sys.executable, "-c", FIRST_CALL, str(n)], capture_output=True,
                         text=True, check=True)
    return float(out.stdout.strip().splitlines()[-1])


def against_plain_loops(scene, n, repeat):
    from crowdnav import authors

    episodes = experiment.episodes_by_name("authors", scene, n, 0)
    walkable = episodes.walkable_for(scene)
    def call():  # the obvious call: a fitted predictor, nothing precomputed by hand
        return evaluate(DStarLitePolicy(Perfect().fit(scene.trajectories), horizon=1), scene,
                        episodes, n_jobs=1)

    # As a fresh process meets it: the scene's step index, the planner's neighbour
    # table and the recording's cells are built inside the call. Best of ``repeat``
    # fresh processes, as the runs below are best of ``repeat``.
    colds = [first_call_seconds(n) for _ in range(repeat)]
    cold = min(colds)
    print("first calls in fresh processes (s):", " ".join(f"{c:.3f}" for c in colds))
    _, in_this_process = timed(call)
    perfect = Perfect().fit(scene.trajectories)
    steps = steps_for(episodes, scene, DEFAULT_STEP_CAP)
    # Set-ups measured once each: the authors' crowd is cached after its first load.
    setup = {}
    forecasts, setup["table"] = timed(lambda: precompute(perfect, scene, steps))
    _, setup["authors"] = timed(authors.load_crowd)
    (people, ahead), setup["plain"] = timed(lambda: plain_loop.tables(scene, forecasts))
    runs = {
        "call": call,
        "explicit": lambda: evaluate(DStarLitePolicy(precompute(perfect, scene, steps), 1),
                                     scene, episodes),
        "lookup": lambda: evaluate(DStarLitePolicy(forecasts, 1), scene, episodes),
        "asked": lambda: evaluate(DStarLitePolicy(perfect, 1), scene, episodes,
                                  precompute=False),
        "plain": lambda: plain_loop.run(scene, episodes, walkable, people, ahead, 1),
        # Their loop as plain Python (the readable planner): the reference of the ratios.
        "authors": lambda: authors.replay_robot("cuddly", 1.0, 0, episodes=range(n),
                                                split=False, planner=AuthorsDStar),
        "compiled": lambda: authors.replay_robot("cuddly", 1.0, 0, episodes=range(n),
                                                 split=False),
    }
    out, loop = best_of(repeat, runs)
    call = out["call"]
    same = (pd.DataFrame(out["plain"], columns=call.columns).equals(call)
            and all(out[k].equals(call) for k in ("explicit", "lookup", "asked"))
            and out["compiled"].equals(out["authors"]))
    rows = [  # label, run, set-up timed apart from the run
        ("crowdnav `evaluate(DStarLitePolicy(Perfect().fit(...), horizon=1), ...)` as called",
         "call", 0.0),
        ("crowdnav `precompute` + `evaluate` (the table built by hand, inside the run)",
         "explicit", 0.0),
        ("crowdnav `evaluate` alone on a table built before", "lookup", setup["table"]),
        ("crowdnav `evaluate(..., precompute=False)`: Perfect asked at every step", "asked",
         0.0),
        ("plain loop of crowdnav's protocol (`plain_loop.py`, same planner)", "plain",
         setup["table"] + setup["plain"]),
        ("the authors' robot and D* Lite, plain Python (`crowdnav.authors`, cuddly, "
         "`planner=AuthorsDStar`)", "authors", setup["authors"]),
        ("the same, their D* Lite compiled (`crowdnav.authors.dstar_compiled`)", "compiled",
         setup["authors"]),
    ]
    # Conservative: the authors' loop without the loading of its crowd.
    authors_run = loop["authors"]
    print(f"The first {n} of the authors' episodes, horizon 1, open grid, one core, best of "
          f"{repeat} interleaved runs; the records of every crowdnav row and of the plain "
          f"loop of its protocol identical, and the authors' two: {same}")
    print()
    print("| run | set-up apart (s) | run (s) | episodes/s, set-up included | "
          "x the authors' loop (its run alone) |")
    print("|---|---:|---:|---:|---:|")
    for label, key, setup_seconds in rows:
        total = loop[key] + setup_seconds
        print(f"| {label} | {setup_seconds:.2f} | {loop[key]:.2f} | {n / total:.0f} | "
              f"{authors_run / total:.1f}x |")
    print()
    print(f"The call as a user writes it runs {authors_run / loop['call']:.1f}x as many "
          "episodes per second as the authors' loop: the call with its set-up (the forecast "
          "table is built inside it), the authors' loop without the loading of its crowd. "
          f"Its first call in a fresh process took {cold:.2f} s (best of {repeat} processes; "
          f"{n / cold:.0f} episodes/s, {authors_run / cold:.1f}x); in this process, "
          f"{in_this_process:.2f} s.")
    return perfect


def held_out_rates(scene, perfect, n, seed):
    episodes = experiment.held_out_episodes(scene, n, seed=seed)
    print()
    print(f"{len(episodes)} held-out episodes, `evaluate` as called (its forecast table "
          "included):")
    print()
    print("| policy | horizon | episodes/s | steps/s | delay (%) | MRP |")
    print("|---|---:|---:|---:|---:|---:|")
    for name, predictor in [("Perfect", perfect), ("Baseline", Baseline())]:
        for horizon in (5, 1):
            policy = DStarLitePolicy(predictor, horizon)
            records, seconds = timed(lambda p=policy: evaluate(p, scene, episodes, n_jobs=1))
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
    parser.add_argument("--authors", type=int, default=300, help="authors' episodes, table 1")
    parser.add_argument("--episodes", type=int, default=1000, help="held-out episodes, table 2")
    parser.add_argument("--trace", type=int, default=100, help="episodes for the D*/A* table")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--repeat", type=int, default=3, help="best of, for table 1")
    args = parser.parse_args()

    scene = experiment.load_scene()
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, "
          f"Python {platform.python_version()}; one core")
    print()
    perfect = Perfect().fit(scene.trajectories)
    if args.authors:
        against_plain_loops(scene, args.authors, args.repeat)
    episodes = held_out_rates(scene, perfect, args.episodes, args.seed) if args.episodes else None
    if args.trace:
        episodes = episodes or experiment.held_out_episodes(scene, args.trace, seed=args.seed)
        dstar_against_astar(scene, perfect, episodes.head(args.trace))


if __name__ == "__main__":
    main()
