"""SocialGRU's prediction errors on notebook 03's test windows of both
protocols (each pinned seed, then mean [lowest, highest]), and what sharing a
cell costs: the errors of the pedestrians who share their current cell with
someone, beside the others', for SocialGRU, constant velocity, the pinned
Behavior-CNN and (given) the forest.

Usage: python scripts/social_gru_errors.py OUT_DIR [--forest-time F.joblib]
       [--forest-random F.joblib] [--models DIR]
"""

import argparse
import json
from pathlib import Path

import pandas as pd
import torch

from crowdnav import data, metrics, pinned
from crowdnav.forests import split_protocols, windows_of
from crowdnav.predictors import ConstantVelocity, RandomForest
from crowdnav.predictors.social_gru import Recording, SocialGRU, shares_cell
from crowdnav.training import manifest
from crowdnav.training import social_gru as training

SEEDS = (0, 1, 2)


def main(out: str, forests: dict, models=None) -> None:
    torch.set_num_threads(1)
    out_dir = Path(out)
    out_dir.mkdir(parents=True, exist_ok=True)
    trajectories = data.load_grand_central()
    annotated = data.load_grand_central(min_length=1, fill_gaps="none")
    homography = data.load_homography()
    rec_trajectories = training.recording()
    rec = Recording(rec_trajectories)
    protocols = split_protocols(trajectories, annotated, 0)
    rows, shared_rows = [], []
    for protocol, split in protocols.items():
        test = windows_of(trajectories, split, "test", None, 0)
        preds = {"ConstantVelocity": ConstantVelocity().predict(test.past)}
        if forests.get(protocol):
            preds["RandomForest"] = RandomForest.load(forests[protocol]).predict(test.past)
        if protocol == "time split":
            cnn = pinned.pinned_behavior_cnn(protocol)
            preds["BehaviorCNN"] = cnn.predict(test.past, ped_id=test.ped_id, step=test.step)
        for seed in SEEDS:
            path = Path(models or manifest.default_models_dir()) / \
                f"social_gru_{protocol.replace(' ', '_')}_seed{seed}.pt"
            if path.exists():
                model = SocialGRU.load(path).observe(rec_trajectories)
                preds[f"SocialGRU seed{seed}"] = model.predict(test.past, ped_id=test.ped_id,
                                                               step=test.step)
        table = metrics.error_table(test, preds, homography).assign(protocol=protocol)
        rows.append(table)
        shared = shares_cell(rec, test)
        for name, pred in preds.items():
            for label, mask in (("shares its cell", shared), ("alone in its cell", ~shared)):
                shared_rows.append({"protocol": protocol, "predictor": name, "windows": label,
                                    "n": int(mask.sum()), "share": float(mask.mean()),
                                    "ADE (px)": metrics.ade(test.future[mask], pred[mask]),
                                    "FDE (px)": metrics.fde(test.future[mask], pred[mask])})
    errors = pd.concat(rows)
    errors.to_csv(out_dir / "errors.csv", index=False)
    pd.DataFrame(shared_rows).to_csv(out_dir / "shared_cells.csv", index=False)
    gru = errors[errors["predictor"].str.startswith("SocialGRU")]
    stats = gru.groupby("protocol")[["NMSE (paper formula)", "ADE (px)", "FDE (px)"]].agg(
        ["mean", "min", "max", "count"])
    stats.to_csv(out_dir / "across_seeds.csv")
    print(errors.round(4).to_string())
    print(pd.DataFrame(shared_rows).round(3).to_string())
    print(stats.round(4).to_string())
    (out_dir / "done.json").write_text(json.dumps({"protocols": list(protocols)}))


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out")
    parser.add_argument("--forest-time", default=None)
    parser.add_argument("--forest-random", default=None)
    parser.add_argument("--models", default=None)
    args = parser.parse_args()
    main(args.out, {"time split": args.forest_time, "random split": args.forest_random},
         args.models)
