"""Notebook 03's random forests (paper, section IV-A-2): the hyper-parameter search as a
recorded training result, and the forests fitted in the background from the run's start.

The search (:func:`crowdnav.predictors.random_forest.tune`: three leaf sizes, 20 and 40
trees, on 50,000 training windows) took some 150 processor-seconds of every full run and
gave the same table each time but for its fit times.  Like the RL robots' learning rates,
it is a training result: recorded in ``models/tuning/`` (:func:`record_tuning`) and read
by the run (:func:`search`); ``crowdnav reproduce --retrain`` searches again.

With the best parameters known when the run starts, nothing the forests need is made by a
notebook: ``crowdnav reproduce`` fits them in a background process beside notebooks 01-03
(:func:`fit_all`), and notebook 03 waits for each (a lock per model file) and loads it.
Fitting the two forests on every training window is most of notebook 03's processor time.
A forest in the model cache fitted on the same windows with the same parameters is
reused; anything else is fitted anew.
"""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd

from crowdnav import cache, data, features, splits
from crowdnav.cache import write_text
from crowdnav.models import forest_path
from crowdnav.predictors.random_forest import RandomForest, tune

__all__ = ["SCALES", "TUNING_DIR", "best_params", "fit_all", "fitted_forest",
           "record_tuning", "search", "split_protocols", "tuning_path", "windows_of"]

SCALES = {
    False: {"n_train": None, "n_eval": None, "n_tune": 50_000,
            "grid": {"n_estimators": [20, 40], "min_samples_leaf": [1, 5, 20]}},
    True: {"n_train": 3_000, "n_eval": 2_000, "n_tune": 2_000,
           "grid": {"n_estimators": [5], "min_samples_leaf": [1, 5]}},
}
"""Notebook 03's sizes, full and smoke: training and test windows (None: all), the
windows of the search and its grid."""

TUNING_DIR = Path(__file__).resolve().parent.parent / "models" / "tuning"
"""Where the recorded searches are (beside the RL robots' learning rates)."""

_DONE_BY = "crowdnav.forests.record_tuning"


def split_protocols(trajectories, annotated, seed: int = 0) -> dict:
    """The paper's random split and crowdnav's time split (docs/design.md, "Splits")."""
    return {"random split": splits.RandomSplit.from_trajectories(trajectories, seed=seed),
            "time split": splits.TimeSplit.from_recording(annotated)}


def windows_of(trajectories, split, part: str, n: int | None, seed: int = 0):
    """The windows of ``part`` of ``split``: all (``n`` None), else ``n`` of them.

    A smoke run samples training windows and evaluates on whole scenes (steps):
    Behavior-CNN reads each once.
    """
    w = features.make_windows(split.select(trajectories, part))
    return w if n is None else w.sample(n, seed) if part == "train" else w.sample_scenes(n, seed)


def tuning_path(smoke: bool = False) -> Path:
    return TUNING_DIR / f"random_forest{'_smoke' if smoke else ''}.csv"


def _key(smoke: bool, seed: int, digest: str) -> dict:
    scale = SCALES[bool(smoke)]
    return {"n_tune": scale["n_tune"], "grid": scale["grid"], "seed": int(seed),
            "annotation_digest": digest}


def _recorded(smoke: bool, seed: int, digest: str) -> pd.DataFrame | None:
    """The recorded search of this scale, seed and data, or None."""
    path = tuning_path(smoke)
    try:
        key = json.loads(path.with_suffix(".json").read_text())
        table = pd.read_csv(path)
    except FileNotFoundError:
        return None
    if {k: key.get(k) for k in _key(smoke, seed, digest)} != _key(smoke, seed, digest):
        return None
    return table


def best_params(table: pd.DataFrame, grid: dict) -> dict:
    """The parameters of the search's first (best) row."""
    return table.iloc[0][list(grid)].astype(int).to_dict()


def search(windows: dict, smoke: bool = False, seed: int = 0, n_jobs: int = 1,
           retrain: bool = False, digest: str = ""):
    """The search's table and its best forest, fitted on the search's windows.

    Parameters
    ----------
    windows : dict
        Notebook 03's windows: ``windows["random split"]["train"]`` and ``["val"]``.
    retrain : bool
        Search again (into this run only; :func:`record_tuning` records a search).
        Otherwise the recorded search of this scale is read; without one (other
        data or seed), the search runs.

    Returns
    -------
    table : pandas.DataFrame
        One row per combination, best first (:func:`~crowdnav.predictors.random_forest.tune`).
    subset_forest : RandomForest
        The best combination fitted on the search's windows alone.
    """
    scale = SCALES[bool(smoke)]
    train = windows["random split"]["train"].sample(scale["n_tune"], seed)
    table = None if retrain else _recorded(smoke, seed, digest)
    if table is None:
        return tune(train, windows["random split"]["val"], scale["grid"], seed=seed,
                    n_jobs=n_jobs, return_best=True)
    # The best forest of the search is a fresh fit of its parameters (tune grows the
    # larger forests as a fresh fit would).
    return table, fitted_forest("tuning subset", train, best_params(table, scale["grid"]), smoke,
                         seed, n_jobs, digest)


def record_tuning(smoke: bool = False, seed: int = 0, n_jobs: int = 1, data_home=None) -> Path:
    """Run the search of notebook 03 and record it in ``models/tuning/``.

    The table (as notebook 03 shows it, with the fit times of this search) goes
    to ``random_forest[_smoke].csv``, what it was run on beside it as JSON.
    """
    trajectories = data.load_grand_central(data_home)
    annotated = data.load_grand_central(data_home, min_length=1, fill_gaps="none")
    scale = SCALES[bool(smoke)]
    split = split_protocols(trajectories, annotated, seed)["random split"]
    windows = {"random split": {part: windows_of(trajectories, split, part,
                                                 scale["n_train" if part == "train" else "n_eval"],
                                                 seed)
                                for part in ("train", "val")}}
    table, _ = search(windows, smoke, seed, n_jobs, retrain=True)
    path = tuning_path(smoke)
    write_text(path, table.to_csv(index=False))
    key = {**_key(smoke, seed, trajectories.digest), "command": _DONE_BY,
           "n_jobs": int(n_jobs)}
    write_text(path.with_suffix(".json"), json.dumps(key, indent=1) + "\n")
    return path


def fitted_forest(name: str, train, params: dict, smoke: bool = False, seed: int = 0,
           n_jobs: int = 1, digest: str = "") -> RandomForest:
    """The forest of ``params`` on ``train``, saved as ``name``: loaded from the model
    cache when it was fitted there on as many windows of the same data with the same
    parameters, else fitted and saved.

    A lock on the model file makes a second caller (notebook 03 while the
    background job fits it) wait, then load.
    """
    path = forest_path(name, smoke)
    wanted = {"n_windows": len(train), "annotation_digest": digest,
              "params": RandomForest(seed=seed, **params).model_params()}

    def fit():
        fitted = RandomForest(seed=seed, n_jobs=n_jobs, **params).fit_windows(train,
                                                                              digest=digest)
        fitted.save(path)
        return fitted

    return cache.cached(path, lambda p: RandomForest.load(p, n_jobs=n_jobs, expect=wanted), fit)


def fit_all(smoke: bool = False, seed: int = 0, n_jobs: int = 1, data_home=None) -> None:
    """Fit (or find in the model cache) notebook 03's forests: the time split's (which
    notebooks 04 and 05 use too), the random split's, and the search's best on its
    windows, with the recorded search's best parameters.

    ``crowdnav reproduce`` runs this in a background process from the run's start.
    Without a recorded search of this scale it does nothing: notebook 03 searches
    and fits.
    """
    trajectories = data.load_grand_central(data_home)
    table = _recorded(smoke, seed, trajectories.digest)
    if table is None:
        return
    scale = SCALES[bool(smoke)]
    best = best_params(table, scale["grid"])
    annotated = data.load_grand_central(data_home, min_length=1, fill_gaps="none")
    for name, split in sorted(split_protocols(trajectories, annotated, seed).items(),
                              reverse=True):
        train = windows_of(trajectories, split, "train", scale["n_train"], seed)
        fitted_forest(name, train, best, smoke, seed, n_jobs, trajectories.digest)
        if name == "random split":
            fitted_forest("tuning subset", train.sample(scale["n_tune"], seed), best, smoke, seed,
                   n_jobs, trajectories.digest)
