"""Short PPO runs of an RL robot at several learning rates, to choose its schedule.

Each run trains one seed for ``--episodes`` episodes and scores the greedy
policy every ``--every`` episodes on the first ``--validation`` episodes of
the robot's dense validation set; every other setting is the robot's default
(:func:`crowdnav.training.ppo.default_config`).  The logs go, one
row per validation, into ``models/tuning/ROBOT_learning_rates.csv``, which
``docs/training.md`` cites for the learning rate that ``crowdnav train`` uses.

    python scripts/ppo_short_runs.py ego-grid --lr 1e-4 3e-4 1e-3
"""

import argparse
import dataclasses
import os
import tempfile
from pathlib import Path

import pandas as pd

from crowdnav.training import ppo as training


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("robot", choices=sorted(training.ROBOTS))
    parser.add_argument("--lr", type=float, nargs="+", required=True)
    parser.add_argument("--episodes", type=int, default=3000)
    parser.add_argument("--every", type=int, default=500)
    parser.add_argument("--validation", type=int, default=100)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    out = Path(__file__).resolve().parents[1] / "models" / "tuning"
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    for lr in args.lr:
        base = training.default_config(args.robot, args.seed)
        # Scored on the first episodes of the dense validation set; never stopped by the rule.
        config = dataclasses.replace(
            base, ppo=dataclasses.replace(base.ppo, lr=lr),
            dense=dataclasses.replace(base.dense, n=args.validation),
            stopping=dataclasses.replace(base.stopping, min_steps=2**62),
            validate_every=args.every, paper_budget=args.every, max_episodes=args.episodes)
        with tempfile.TemporaryDirectory() as scratch:
            training.train_seed(config, out_dir=scratch, progress=True)
            log = pd.read_csv(Path(scratch) / f"{config.name}.csv")
        rows.append(log.assign(robot=args.robot, lr=lr, seed=args.seed))
    table = pd.concat(rows)
    path = out / f"{args.robot.replace('-', '_')}_learning_rates.csv"
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    table.to_csv(tmp, index=False)
    os.replace(tmp, path)
    print(table[["lr", "episodes", "MRP", "SP", "delay (%)", "success rate"]].to_string())
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
