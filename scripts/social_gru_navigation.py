"""D* Lite with SocialGRU on the held-out and the authors' episodes, beside
RandomForest and ConstantVelocity on the same episodes, judged paired.

For each pinned seed: ``tau`` chosen on the validation window
(:func:`crowdnav.training.social_gru.choose_tau`), the held-out occupancy
hit rate and false alarms at ``t+1`` (as notebook 05 counts them), and D*
Lite's records with the mean paths rasterised and with the cells of chance
at least ``tau``; for seed 0 also a sweep of ``tau``.  Differences of MRP and
delay with the forest and constant velocity are paired bootstrap intervals
over the same episodes (:func:`paired`, a local function: the project's
``crowdnav.stats`` has no paired bootstrap yet).

Usage: python scripts/social_gru_navigation.py OUT_DIR [--forest FOREST.joblib] [--n 1000]
(the forest of notebook 03 on the time split; without it the forest's
held-out records are taken from ``figures/04_records_RandomForest.csv`` when
those are of the same episodes, and it is left out on the authors' episodes).
"""

import json
from pathlib import Path

import numpy as np
import pandas as pd
import torch

from crowdnav import experiment, results, sim, stats
from crowdnav.episodes import EpisodeSet
from crowdnav.evaluate import evaluate, saved_records, summarise
from crowdnav.policies import DStarLitePolicy
from crowdnav.predictors import ConstantVelocity, Perfect, Precomputed, RandomForest, precompute
from crowdnav.predictors.base import PACKED_BYTES, pack
from crowdnav.predictors.precomputed import steps_for
from crowdnav.predictors.social_gru import SocialGRU
from crowdnav.training import manifest
from crowdnav.training import social_gru as training

SEEDS = (0, 1, 2)
SWEEP = (0.3, 0.4, 0.45, 0.5, 0.6, 0.7)
HORIZON = {"held-out": 5, "authors' 975": 1}  # as notebook 05


def paired(a, b, n_resamples: int = 2000, seed: int = 0, level: float = 0.95) -> dict:
    """``a - b`` of MRP (total) and delay (%) with a percentile bootstrap
    interval, both resampled with the same episodes (``a`` and ``b`` are the
    records of two robots on the same episodes, in the same order)."""
    if not np.array_equal(a["episode"].to_numpy(), b["episode"].to_numpy()):
        raise ValueError("paired records must be of the same episodes in the same order")
    weights = stats.resample_weights(len(a), n_resamples, seed)
    names = ("MRP", "delay (%)")
    ra, rb = stats.resampled(a, weights, names), stats.resampled(b, weights, names)
    tail = (1 - level) / 2 * 100
    out = {}
    for name in names:
        diff = ra[name] - rb[name]
        point = summarise(a)[name] - summarise(b)[name]
        low, high = np.nanpercentile(diff, [tail, 100 - tail])
        out[name] = {"difference": float(point), "low": float(low), "high": float(high)}
    return out


def main(out: str, forest_path: str | None = None, n: int = 1000, models=None,
         seeds=SEEDS) -> None:
    torch.set_num_threads(1)
    out_dir = Path(out)
    out_dir.mkdir(parents=True, exist_ok=True)
    scene = experiment.load_scene()
    sets = {"held-out": experiment.held_out_episodes(scene, n, seed=0),
            "authors' 975": experiment.episodes_by_name("authors", scene, 0 if n >= 975 else n,
                                                        0)}
    steps = {k: steps_for(e, scene, sim.DEFAULT_STEP_CAP) for k, e in sets.items()}
    truth = precompute(Perfect().fit(scene.trajectories), scene, steps["held-out"])
    figures = manifest.default_models_dir().parent / "figures"
    baselines = {"ConstantVelocity": ConstantVelocity()}
    if forest_path:
        baselines["RandomForest"] = RandomForest.load(forest_path)
    kept = out_dir / "summary.json"
    summary = json.loads(kept.read_text()) if kept.exists() else {
        "agreement": {}, "tau": {}, "paired": {}, "summaries": {}}
    records = {}

    def run(set_name, label, table):
        path = out_dir / f"records {set_name} {label}.csv"
        earlier = saved_records(path, sets[set_name]) if path.exists() else None
        rec = earlier if earlier is not None else evaluate(
            DStarLitePolicy(table, horizon=HORIZON[set_name]), scene, sets[set_name], n_jobs=1,
            seed=0)
        records[(set_name, label)] = rec
        rec.to_csv(path, index=False)
        summary["summaries"][f"{set_name} | {label}"] = {
            k: float(v) for k, v in summarise(rec).items()}
        print(set_name, label, summarise(rec), flush=True)
        kept.write_text(json.dumps(summary, indent=1, default=float))  # partial results too

    for name, predictor in baselines.items():
        for set_name in sets:
            done = out_dir / f"records {set_name} {name}.csv"
            if done.exists() and name in summary["agreement"]:
                records[(set_name, name)] = saved_records(done, sets[set_name])
                if records[(set_name, name)] is not None:
                    continue
            table = precompute(predictor, scene, steps[set_name])
            run(set_name, name, table)
            if set_name == "held-out":
                summary["agreement"][name] = results.occupancy_agreement(
                    table, truth, steps["held-out"])
    cv_saved = figures / "04_records_ConstantVelocity.csv"
    if cv_saved.exists() and ("held-out", "ConstantVelocity") in records:
        # The committed figures' records of the same episodes, remade here: the same simulator.
        summary["ConstantVelocity as figures/"] = bool(pd.read_csv(cv_saved).equals(
            records[("held-out", "ConstantVelocity")]))
    saved = figures / "04_records_RandomForest.csv"
    shown = EpisodeSet.load(figures / "04_held_out_episodes.csv")
    if "RandomForest" not in baselines and saved.exists() and np.array_equal(
            shown.start_step, sets["held-out"].start_step):
        records[("held-out", "RandomForest")] = pd.read_csv(saved)
    for seed in seeds:
        path = Path(models or manifest.default_models_dir()) / \
            f"social_gru_time_split_seed{seed}.pt"
        if not path.exists():
            continue
        model = SocialGRU.load(path).observe(scene.trajectories)
        tau, sweep = training.choose_tau(model, scene)
        sweep.to_csv(out_dir / f"validation sweep seed{seed}.csv", index=False)
        summary["tau"][seed] = tau
        # The mean paths and the chosen tau on both sets; seed 0 also the sweep, on the
        # held-out episodes, from one table of chances thresholded at each tau.
        tables = {}
        for set_name in sets:
            tables[(set_name, None)] = precompute(model, scene, steps[set_name])
            taus = list(dict.fromkeys([tau, *(SWEEP if seed == 0 and set_name == "held-out"
                                               else ())]))
            asked = np.asarray(steps[set_name])
            packed = {t: np.zeros((len(asked), PACKED_BYTES), np.uint8) for t in taus}
            for lo, chances in model.probability_table(scene, asked):
                for t in taus:
                    packed[t][lo:lo + len(chances)] = pack(chances >= t)
            for t in taus:
                tables[(set_name, t)] = Precomputed(packed[t], int(asked[0]),
                                                    f"SocialGRU tau={t:g}")
        for (set_name, t), table in tables.items():
            label = f"SocialGRU seed{seed}" + ("" if t is None else f" tau={t:g}")
            if set_name == "held-out":
                summary["agreement"][label] = results.occupancy_agreement(
                    table, truth, steps["held-out"])
                print(label, summary["agreement"][label], flush=True)
            run(set_name, label, table)
            for other in ("RandomForest", "ConstantVelocity"):
                if (set_name, other) in records:
                    summary["paired"][f"{set_name} | {label} - {other}"] = paired(
                        records[(set_name, label)], records[(set_name, other)])
        (out_dir / "summary.json").write_text(json.dumps(summary, indent=1, default=float))
    (out_dir / "summary.json").write_text(json.dumps(summary, indent=1, default=float))


if __name__ == "__main__":
    import argparse

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out")
    parser.add_argument("--forest", default=None)
    parser.add_argument("--n", type=int, default=1000)
    parser.add_argument("--models", default=None, help="folder of the weights (models/)")
    parser.add_argument("--seeds", type=int, nargs="+", default=list(SEEDS))
    args = parser.parse_args()
    main(args.out, args.forest, args.n, args.models, args.seeds)
