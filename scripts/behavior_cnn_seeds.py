"""Behavior-CNN's seeds against the forest: where each stopped, and its test NMSE.

For every Behavior-CNN in ``models/MANIFEST`` (the pinned pair and the seeds
``behavior_cnn_<protocol>_seed<S>``): the epoch it stopped at and the one kept,
its processor time, its validation loss and the paper's NMSE on the
protocol's test windows (:func:`crowdnav.training.behavior_cnn.test_nmse`);
then, per protocol, the seeds' NMSE as mean [lowest, highest] beside the
forest's from ``figures/03_prediction_errors.csv`` (notebook 03).

    python scripts/behavior_cnn_seeds.py
"""

from pathlib import Path

import pandas as pd
import torch

from crowdnav.predictors.behavior_cnn import BehaviorCNN
from crowdnav.training import behavior_cnn as training
from crowdnav.training import manifest

ROOT = Path(__file__).resolve().parents[1]


def main() -> int:
    torch.set_num_threads(1)
    rows = []
    for name, item in sorted(manifest.read_manifest().items()):
        if item["kind"] != "behavior-cnn":
            continue
        model = BehaviorCNN.load(manifest.verify_file(name))
        split_seed = item["settings"].get("split_seed", item["seed"])
        rows.append({"model": name, "protocol": item["protocol"], "seed": item["seed"],
                     "lr": item["settings"]["lr"], "stopped": item["stopped"]["reason"],
                     "epochs": item["stopped"]["epoch"], "kept": item["stopped"]["best_epoch"],
                     "processor min": round(item["processor_seconds"] / 60, 1),
                     "validation loss": item["validation"]["loss"],
                     "test NMSE": training.test_nmse(model, item["protocol"],
                                                     split_seed=split_seed)})
        print(rows[-1], flush=True)
    table = pd.DataFrame(rows)
    print(table.to_string(index=False))
    forest = pd.read_csv(ROOT / "figures" / "03_prediction_errors.csv")
    forest = forest[forest["predictor"] == "RandomForest"].set_index("protocol")
    seeds = table[table["model"].str.contains("_seed")]
    for protocol, runs in seeds.groupby("protocol"):
        nmse = runs["test NMSE"]
        print(f"{protocol}: Behavior-CNN {nmse.mean():.5f} [{nmse.min():.5f}, {nmse.max():.5f}] "
              f"over {len(runs)} seed(s); the forest "
              f"{forest.loc[protocol, 'NMSE (paper formula)']:.5f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
