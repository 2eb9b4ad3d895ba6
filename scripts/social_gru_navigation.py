"""D* Lite with SocialGRU on the held-out and the authors' episodes, beside
RandomForest and ConstantVelocity on the same episodes, judged paired.

For each pinned seed: ``tau`` as chosen on the validation episodes
(:func:`crowdnav.training.occupancy_threshold.chosen_tau`, from
``models/tuning/social_gru_tau.json``), the held-out occupancy hit rate and
false alarms at ``t+1`` (as notebook 05 counts them), and D* Lite's records
with the cells of chance at least ``tau``; for seed 0 also the sweep of every
``tau`` of the rule on the held-out episodes (the curve notebook 05 draws, never
used to choose).  Differences with the forest and constant velocity are
:func:`crowdnav.stats.compare`'s paired bootstrap over the same episodes.

Usage: python scripts/social_gru_navigation.py OUT_DIR [--forest FOREST.joblib] [--n 1000]
       [--record models/tuning/social_gru_held_out.csv] [--reuse]
(the forest of notebook 03 on the time split, by default where notebook 03 saves it).
"""

import json
from pathlib import Path

import numpy as np
import pandas as pd
import torch

from crowdnav import experiment, results, sim, stats
from crowdnav.evaluate import evaluate, summarise
from crowdnav.policies import DStarLitePolicy
from crowdnav.predictors import ConstantVelocity, Perfect, RandomForest, precompute
from crowdnav.predictors.precomputed import steps_for
from crowdnav.training import manifest
from crowdnav.training import occupancy_threshold as threshold
from crowdnav.training.social_gru import pinned_social_gru

SEEDS = (0, 1, 2)
HORIZON = {"held-out": 5, "authors' 975": 1}  # as notebook 05
STATISTICS = ("caused", "MRP", "delay (%)", "success rate")


def main(out: str, forest_path: str | None = None, n: int = 1000, seeds=SEEDS,
         record: str | None = None, reuse: bool = False) -> None:
    torch.set_num_threads(1)
    out_dir = Path(out)
    out_dir.mkdir(parents=True, exist_ok=True)
    scene = experiment.load_scene()
    sets = {"held-out": experiment.held_out_episodes(scene, n, seed=0),
            "authors' 975": experiment.episodes_by_name("authors", scene, 0 if n >= 975 else n,
                                                        0)}
    steps = {k: steps_for(e, scene, sim.DEFAULT_STEP_CAP) for k, e in sets.items()}
    truth = precompute(Perfect().fit(scene.trajectories), scene, steps["held-out"])
    baselines = {"ConstantVelocity": ConstantVelocity(),
                 "RandomForest": RandomForest.load(forest_path or
                                                   experiment.forest_path("time split"))}
    summary = {"agreement": {}, "tau": {}, "summaries": {}}
    records, rows = {}, []

    def run(set_name, label, table):
        path = out_dir / f"records {set_name} {label}.csv"
        rec = pd.read_csv(path) if reuse and path.exists() else None
        if rec is None or not np.array_equal(rec["start_step"], sets[set_name].start_step):
            rec = evaluate(DStarLitePolicy(table, horizon=HORIZON[set_name]), scene,
                           sets[set_name], n_jobs=1, seed=0)
            rec.to_csv(path, index=False)
        records[(set_name, label)] = rec
        summary["summaries"][f"{set_name} | {label}"] = {
            k: float(v) for k, v in summarise(rec).items()}
        if set_name == "held-out":
            summary["agreement"][label] = results.occupancy_agreement(
                table, truth, steps["held-out"])
        print(set_name, label, summarise(rec), flush=True)
        (out_dir / "summary.json").write_text(json.dumps(summary, indent=1, default=float))

    for name, predictor in baselines.items():
        for set_name in sets:
            run(set_name, name, precompute(predictor, scene, steps[set_name]))
    for seed in seeds:
        tau = threshold.chosen_tau(seed)
        summary["tau"][seed] = tau
        model = pinned_social_gru("time split", seed, scene)
        for set_name in sets:
            taus = [tau, *(t for t in threshold.TAUS if t != tau)] if (
                seed == 0 and set_name == "held-out") else [tau]
            tables = threshold.thresholded_tables(model, scene, steps[set_name], taus)
            for t, table in tables.items():
                label = f"SocialGRU seed{seed} tau={t:g}"
                run(set_name, label, table)
                for other in baselines:
                    compared = stats.compare(records[(set_name, other)],
                                             records[(set_name, label)], STATISTICS)
                    rows.append(compared.rename(columns={"a": "value a", "b": "value b"})
                                .reset_index().assign(
                        **{"episode set": set_name, "seed": seed, "tau": t,
                           "chosen": t == tau, "a": f"D* Lite + {other}",
                           "b": "D* Lite + SocialGRU"}))
    table = pd.concat(rows, ignore_index=True)
    table.to_csv(out_dir / "paired.csv", index=False)
    if record:
        from crowdnav import cache

        chosen = table[table["chosen"]].drop(columns="chosen")
        cache.write_text(record, chosen.to_csv(index=False))
    print(table[table["chosen"]].to_string(), flush=True)


if __name__ == "__main__":
    import argparse

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out")
    parser.add_argument("--forest", default=None)
    parser.add_argument("--n", type=int, default=1000)
    parser.add_argument("--seeds", type=int, nargs="+", default=list(SEEDS))
    parser.add_argument("--record", default=None,
                        help=f"also write the chosen rows here (e.g. "
                             f"{manifest.default_models_dir().name}/tuning/"
                             "social_gru_held_out.csv)")
    parser.add_argument("--reuse", action="store_true",
                        help="take the records OUT_DIR already holds of the same episodes")
    args = parser.parse_args()
    main(args.out, args.forest, args.n, args.seeds, args.record, args.reuse)
