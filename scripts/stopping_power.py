"""The paired stopping rule's noise, measured on pinned checkpoints.

Scores pinned RL models on the dense validation set
(:func:`crowdnav.training.validation.dense_validation`), writes each
episode's caused collisions and lost steps to
``models/tuning/dense_validation_costs.csv``, and prints the paired further
improvement (:func:`crowdnav.training.stopping.further_improvement`) of every
pair of one robot's models: two seeds at the same stage differ by more than
two checkpoints of one run a quarter apart, so their paired standard error
bounds the rule's noise from above (``docs/training.md``, "Power").

    python scripts/stopping_power.py ego_grid_seed0 ego_grid_seed1 ego_grid_seed2
"""

import argparse
import itertools
from pathlib import Path

import numpy as np
import pandas as pd
import torch

from crowdnav import cache
from crowdnav.evaluate import evaluate
from crowdnav.sim import load_scene
from crowdnav.training import manifest
from crowdnav.training.ppo import ROBOTS
from crowdnav.training.stopping import PairedStop, episode_costs, further_improvement
from crowdnav.training.validation import DenseValidation, dense_validation


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("models", nargs="+", help="pinned model names (models/MANIFEST)")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    entries = manifest.read_manifest()
    scene = load_scene()
    settings = DenseValidation()
    dense_scene, episodes, density = dense_validation(scene, settings)
    print({k: round(v, 3) for k, v in density.items()})
    costs, frames = {}, []
    for name in args.models:
        kind = entries[name]["kind"]
        policy = ROBOTS[kind].code.POLICY.load(manifest.verify_file(name))
        records = evaluate(policy, dense_scene, episodes, n_jobs=1, step_cap=settings.step_cap)
        costs[name] = episode_costs(records, 0)
        frames.append(pd.DataFrame({"model": name, "episode": np.arange(len(records)),
                                    "caused": costs[name].caused, "lost": costs[name].lost}))
        print(f"{name}: caused {costs[name].caused.sum()}, lost steps {costs[name].lost.sum():.0f}",
              flush=True)
    path = Path(__file__).resolve().parents[1] / "models" / "tuning" / \
        "dense_validation_costs.csv"
    cache.write_text(path, pd.concat(frames).to_csv(index=False))
    rule = PairedStop()
    for a, b in itertools.permutations(args.models, 2):
        if entries[a]["kind"] != entries[b]["kind"]:
            continue
        gain = further_improvement(costs[a], costs[b], rule)
        se = {k: (upper - estimate) / 1.645 for k, (estimate, upper) in gain.items()}
        print(f"{b} over {a}: " + ", ".join(
            f"{k} {100 * e:+.2f}% (upper {100 * u:.2f}%, se {100 * se[k]:.2f}%)"
            for k, (e, u) in gain.items()))
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
