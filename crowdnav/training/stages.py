"""What each stage of the forecast robots gives on validation, before any PPO.

``python -m crowdnav.training.stages`` evaluates, on the RL trainer's fixed
validation episodes (:func:`crowdnav.training.ppo.validation_episodes`), for
each predictor of :data:`crowdnav.training.forecasts.FORECASTS` at its test-time
fit:

* D* Lite + the predictor at horizons 1..5 (the planner's frontier; horizon 5
  is the expert of the warm start and, move for move, the untrained residual
  robot);
* the untrained forecast robot (its path prior: D* Lite ignoring pedestrians);
* the forecast robot behaviour-cloned from D* Lite on the out-of-fold training
  forecasts (:mod:`crowdnav.training.imitation`), before PPO;

and D* Lite ignoring pedestrians.  The table goes to
``models/tuning/rl_stages.csv`` (a training result, like the learning-rate
searches beside it), with what it was run on as JSON.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time

import pandas as pd
import torch

from crowdnav import data
from crowdnav.cache import write_text
from crowdnav.evaluate import evaluate
from crowdnav.forests import TUNING_DIR
from crowdnav.frontier import HORIZONS, planner_points, point
from crowdnav.policies.ego_grid import EgoGridNetwork
from crowdnav.policies.forecast_grid import ForecastEgoPolicy
from crowdnav.predictors.precomputed import episode_steps, precompute, steps_for
from crowdnav.sim import load_scene
from crowdnav.training import forecasts, ppo, screen
from crowdnav.training.imitation import Cloning, behaviour_clone, demonstrations

__all__ = ["main", "stages"]


def stages(names=tuple(forecasts.FORECASTS), n_validation: int = 300, data_home=None,
           cloning: Cloning | None = None) -> pd.DataFrame:
    """The table of the module docstring, one row per robot and stage."""
    cloning = cloning or Cloning()
    torch.set_num_threads(1)
    scene = load_scene(data_home)
    config = screen.config("residual-rf", n_validation=n_validation)
    pool = ppo.training_pool(scene, config, data_home)
    validation = ppo.validation_episodes(scene, config, data_home)
    cap = config.ppo.step_cap
    steps = episode_steps(validation, scene, cap)
    rows = planner_points(scene, validation, {"none": None}, step_cap=cap).to_dict("records")
    for name in names:
        start = time.process_time()
        test = precompute(forecasts.test_forecaster(name, data_home), scene, steps)
        rows += planner_points(scene, validation, {name: test}, HORIZONS,
                               step_cap=cap).to_dict("records")
        robot = ForecastEgoPolicy(test)
        rows.append(point(evaluate(robot, scene, validation, step_cap=cap),
                          robot="forecast robot, untrained", predictor=name))
        training = forecasts.training_table(name, scene, steps_for(pool, scene, cap), data_home)
        windows, moves = demonstrations(scene, pool, training, config.ppo, cloning,
                                        ForecastEgoPolicy.channels)
        network = EgoGridNetwork(channels=ForecastEgoPolicy.channels)
        torch.manual_seed(cloning.seed)
        log = behaviour_clone(network, windows, moves, cloning)
        rows.append(point(evaluate(ForecastEgoPolicy(test, network), scene, validation,
                                   step_cap=cap),
                          robot="forecast robot, behaviour-cloned", predictor=name,
                          agreement=log[-1]["agreement"],
                          **{"processor seconds": time.process_time() - start}))
    return pd.DataFrame(rows)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(prog="python -m crowdnav.training.stages",
                                     description=__doc__.splitlines()[0])
    parser.add_argument("--n-validation", type=int, default=300)
    args = parser.parse_args(argv)
    table = stages(n_validation=args.n_validation)
    path = TUNING_DIR / "rl_stages.csv"
    write_text(path, table.to_csv(index=False))
    key = {"command": f"python -m crowdnav.training.stages --n-validation {args.n_validation}",
           "cloning": dataclasses.asdict(Cloning()), "step_cap": screen.FIELD_PPO.step_cap,
           "annotation_digest": data.load_grand_central().digest}
    write_text(path.with_suffix(".json"), json.dumps(key, indent=1) + "\n")
    print(table.to_string())


if __name__ == "__main__":
    main()
