"""A committed forecast robot against D* Lite + the same predictor on held-out episodes.

``python -m crowdnav.training.held_out NAME... [--seeds 0 1] [--n 1000]`` evaluates each
robot ``NAME`` of ``models/MANIFEST`` (seeing its test-time predictor) and D* Lite +
that predictor (horizon 5) on the held-out episodes of notebook 04
(:func:`crowdnav.experiment.held_out_episodes`, generator seed by seed), and compares
them paired, episode by episode: a bootstrap over episodes of the difference in MRP,
in caused collisions and in delay (robot minus planner; the same resampled episodes
for both).  The table goes to ``models/tuning/rl_held_out.csv``.
"""

from __future__ import annotations

import argparse

import numpy as np
import pandas as pd

from crowdnav import experiment
from crowdnav.cache import write_text
from crowdnav.evaluate import evaluate
from crowdnav.forests import TUNING_DIR
from crowdnav.frontier import point
from crowdnav.policies import DStarLitePolicy
from crowdnav.predictors.precomputed import precompute, steps_for
from crowdnav.sim import DEFAULT_STEP_CAP
from crowdnav.stats import resample_weights, resampled
from crowdnav.training import manifest
from crowdnav.training.forecasts import load_robot

__all__ = ["compare", "main", "paired_difference"]

STATISTICS = ("MRP", "caused", "delay (%)")


def paired_difference(robot, planner, n_resamples: int = 2000, seed: int = 0) -> dict:
    """95% percentile intervals of ``robot - planner`` for :data:`STATISTICS`, both
    record sets resampled with the same episode weights."""
    weights = resample_weights(len(robot), n_resamples, seed)
    out = {}
    for name in STATISTICS:
        wanted = [name]
        if name == "caused":
            a = weights @ (robot["SP"] + robot["MRP"] + robot["swaps"]).to_numpy(float)
            b = weights @ (planner["SP"] + planner["MRP"] + planner["swaps"]).to_numpy(float)
        else:
            a = resampled(robot, weights, wanted)[name]
            b = resampled(planner, weights, wanted)[name]
        low, high = np.nanpercentile(a - b, [2.5, 97.5])
        out[f"{name} difference low"], out[f"{name} difference high"] = low, high
    return out


def compare(names, seeds=(0, 1), n: int = 1000, data_home=None,
            models_dir=None) -> pd.DataFrame:
    """One row per model, episode draw and robot (the robot, then D* Lite + its
    predictor).

    ``names``: one committed model or several (seeds of one design); they must
    see the same predictor, whose forecasts are tabled, and D* Lite + it
    evaluated, once per draw for all of them.
    """
    names = [names] if isinstance(names, str) else list(names)
    scene = experiment.load_scene(data_home)
    robots = {name: load_robot(manifest.verify_file(name, models_dir), data_home)
              for name in names}
    predictor = robots[names[0]].predictor  # the test-time forecaster
    seen = {r.predictor.name for r in robots.values()}
    if len(seen) > 1:
        raise ValueError(f"models {names} see different predictors {sorted(seen)}: "
                         "compare them one at a time")
    rows = {name: [] for name in names}  # each model's rows together, draw by draw
    for seed in seeds:
        episodes = experiment.held_out_episodes(scene, n, seed=seed, data_home=data_home)
        table = precompute(predictor, scene, steps_for(episodes, scene, DEFAULT_STEP_CAP))
        planner = evaluate(DStarLitePolicy(table), scene, episodes, seed=seed)
        for name, robot in robots.items():
            robot.predictor = table  # each draw gets its own table
            learned = evaluate(robot, scene, episodes, seed=seed)
            diff = paired_difference(learned, planner, seed=seed)
            rows[name] += [point(learned, model=name, robot=robot.name, episodes_seed=seed,
                                 **diff),
                           point(planner, model=name, robot=f"D* Lite + {table.name}",
                                 episodes_seed=seed)]
    return pd.DataFrame([row for name in names for row in rows[name]])


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(prog="python -m crowdnav.training.held_out",
                                     description=__doc__.splitlines()[0])
    parser.add_argument("names", nargs="+", metavar="NAME")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1])
    parser.add_argument("--n", type=int, default=1000)
    args = parser.parse_args(argv)
    table = compare(args.names, tuple(args.seeds), args.n)
    path = TUNING_DIR / "rl_held_out.csv"
    try:
        before = pd.read_csv(path)
        before = before[~before["model"].isin(args.names)]
    except FileNotFoundError:
        before = None
    table = pd.concat([before, table], ignore_index=True) if before is not None else table
    write_text(path, table.to_csv(index=False))
    print(table.to_string())


if __name__ == "__main__":
    main()
