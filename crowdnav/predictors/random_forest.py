"""Random forest regression of the next five positions (paper, section IV-A-2).

The 31 features of :mod:`crowdnav.features` in, the 10 offsets of the next
five positions from the current one out (the paper: "relative to their
original position"), with scikit-learn's :class:`RandomForestRegressor`.
"""

from __future__ import annotations

import copy
import itertools
import os
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import joblib
import numpy as np
import pandas as pd
import sklearn
from sklearn.ensemble import RandomForestRegressor
from tqdm.auto import tqdm

import crowdnav
from crowdnav import cache, metrics
from crowdnav.features import FEATURE_NAMES, N_FUTURE, check_past, features, make_windows
from crowdnav.predictors.base import Predictor

__all__ = ["MODEL_FORMAT", "RandomForest", "tune"]

MODEL_FORMAT = 1
"""Version of the saved-model layout; a file of another version is refused."""


class RandomForest(Predictor):
    """Random forest on the paper's 31 features.

    Parameters
    ----------
    n_estimators : int, default 40
        The authors' best of 20 / 30 / 40 trees.
    min_samples_leaf : int, default 5
    max_features : float or int or str, default 1.0
    seed : int, default 0
    n_jobs : int, default 1
        Cores used to grow and to query the trees.
    """

    name = "RandomForest"
    needs_fit = True
    rowwise = True
    """Each pedestrian's forecast depends on its own history alone, so
    :func:`~crowdnav.predictors.precompute` predicts many steps in one call."""
    runtime_params = ("n_jobs",)
    """The cores change how fast the trees grow, not the trees: not in the metadata."""

    def __init__(self, n_estimators: int = 40, min_samples_leaf: int = 5,
                 max_features=1.0, seed: int = 0, n_jobs: int = 1):
        if n_estimators < 1 or min_samples_leaf < 1:
            raise ValueError("n_estimators and min_samples_leaf must be at least 1")
        self.n_estimators = int(n_estimators)
        self.min_samples_leaf = int(min_samples_leaf)
        self.max_features = max_features
        self.seed = int(seed)
        self.n_jobs = n_jobs
        self.metadata: dict = {}

    def _estimator(self):
        return RandomForestRegressor(
            n_estimators=self.n_estimators, min_samples_leaf=self.min_samples_leaf,
            max_features=self.max_features, random_state=self.seed, n_jobs=self.n_jobs,
        )

    def fit(self, trajectories) -> RandomForest:
        """Fit on every window of ``trajectories`` (annotated positions only)."""
        return self.fit_windows(make_windows(trajectories), digest=trajectories.digest)

    def fit_windows(self, windows, digest: str = "") -> RandomForest:
        """Fit on prepared :class:`~crowdnav.features.Windows`."""
        if len(windows) == 0:
            raise ValueError("no training windows")
        start = time.perf_counter()
        target = (windows.future - windows.current[:, None]).reshape(len(windows), -1)
        self._model = self._estimator().fit(features(windows.past), target)
        self._fitted = True
        self.metadata = {
            "format": MODEL_FORMAT,
            "crowdnav": crowdnav.__version__,
            "sklearn": sklearn.__version__,
            "params": self.model_params(),
            "features": list(FEATURE_NAMES),
            "n_windows": len(windows),
            "n_pedestrians": int(len(np.unique(windows.ped_id))),
            "annotation_digest": digest,
            "fit_seconds": time.perf_counter() - start,
        }
        return self

    def grown(self, n_estimators: int, windows) -> RandomForest:
        """A copy of this forest with trees added up to ``n_estimators``.

        ``windows`` must be the ones it was fitted on.  The result equals a
        fresh fit with ``n_estimators`` trees (scikit-learn seeds the added
        trees as that fit would); this forest is left as it is.  Its
        ``fit_seconds`` is the time of the added trees.
        """
        self._check_fitted()
        if n_estimators < self.n_estimators:
            raise ValueError(f"cannot grow {self.n_estimators} trees into {n_estimators}")
        out = copy.copy(self)
        out.n_estimators = int(n_estimators)
        out._model = copy.copy(self._model)
        out._model.estimators_ = list(self._model.estimators_)  # warm start appends here
        start = time.perf_counter()
        target = (windows.future - windows.current[:, None]).reshape(len(windows), -1)
        out._model.set_params(warm_start=True, n_estimators=int(n_estimators), n_jobs=self.n_jobs)
        out._model.fit(features(windows.past), target)
        out._model.set_params(warm_start=False)
        out.metadata = {**self.metadata, "params": out.model_params(),
                        "fit_seconds": time.perf_counter() - start}
        return out

    def predict(self, past, ped_id=None, step=None) -> np.ndarray:
        self._check_fitted()
        past = check_past(past)
        if len(past) == 0:
            return np.empty((0, N_FUTURE, 2))
        offsets = _mean_of_trees(self._model, features(past), self.n_jobs)
        return past[:, -1:, :] + offsets.reshape(len(past), N_FUTURE, 2)

    def save(self, path: os.PathLike | str) -> Path:
        """Write the fitted model and its metadata with joblib."""
        self._check_fitted()
        return cache.save_model(path, self.metadata, _dump, model=self._model)

    @classmethod
    def load(cls, path: os.PathLike | str, n_jobs: int = 1,
             expect: dict | None = None) -> RandomForest:
        """Read a model written by :meth:`save`.

        ``expect`` names metadata the model must carry (e.g. ``params``,
        ``n_windows``, ``annotation_digest``), so that notebook 03 reuses a
        forest it fitted before on the same windows instead of fitting it
        again (minutes of its full run) and refits a stale one.

        Raises
        ------
        ValueError
            When the file is not a crowdnav random forest, was written by
            another model format or scikit-learn version, or differs from
            ``expect``.
        FileNotFoundError
            When there is no file.
        """
        path = Path(path)
        if not path.exists():
            raise FileNotFoundError(f"no random forest at {path}; notebook 03 fits and saves it")
        try:
            saved, meta = cache.load_model(path, cache.load_joblib)
        except cache.CorruptEntry:
            raise  # untrusted or damaged: refused unread, or rebuilt with a warning
        except Exception as err:
            raise ValueError(f"{path}: not a readable crowdnav model ({err})") from err
        if meta.get("format") != MODEL_FORMAT:
            raise ValueError(
                f"{path}: model format {meta.get('format')!r}, this crowdnav reads "
                f"{MODEL_FORMAT}; retrain it"
            )
        if meta.get("sklearn") != sklearn.__version__:
            raise ValueError(
                f"{path}: written with scikit-learn {meta.get('sklearn')}, this is "
                f"{sklearn.__version__}; retrain it (trees do not survive version changes)"
            )
        cache.check_metadata(path, meta, expect)
        p = meta["params"]
        model = cls(p["n_estimators"], p["min_samples_leaf"], p["max_features"], p["seed"], n_jobs)
        model._model, model.metadata, model._fitted = saved["model"], meta, True
        return model


def _dump(obj, file) -> None:
    joblib.dump(obj, file, compress=3)


def _mean_of_trees(forest, x, n_jobs: int) -> np.ndarray:
    """``forest.predict(x)``, the trees' predictions added in the trees' order.

    scikit-learn's ``predict`` with ``n_jobs > 1`` adds each tree's prediction
    as its thread finishes, so the order of the additions, and with it the last
    bits of the mean, change from run to run.  Here ``n_jobs`` trees at a time
    predict side by side (a tree's prediction releases the GIL), and their
    predictions are added in order: the result is the one-thread result, for
    any ``n_jobs``.
    """
    x = forest._validate_X_predict(x)  # float32, as the trees read it
    trees = forest.estimators_
    total = np.zeros((len(x), forest.n_outputs_))
    workers = max(1, min(int(n_jobs), len(trees)))
    with ThreadPoolExecutor(max_workers=workers) as pool:
        for first in range(0, len(trees), workers):
            block = trees[first:first + workers]
            for prediction in pool.map(lambda t: t.predict(x, check_input=False), block):
                total += prediction.reshape(len(x), -1)
    return total / len(trees)


def tune(train, val, grid: dict, seed: int = 0, n_jobs: int = 1, progress: bool = False,
         return_best: bool = False):
    """Validation error of each hyper-parameter combination.

    Forests that differ only in ``n_estimators`` are grown from one another
    (scikit-learn's ``warm_start``, which seeds the added trees as a fresh
    fit would): the larger forest is the same model, for the cost of its
    extra trees alone.

    Parameters
    ----------
    train, val : crowdnav.features.Windows
    grid : dict of str to list
        Keyword arguments of :class:`RandomForest` and the values to try.
    return_best : bool, default False
        Also return the best forest, fitted on ``train``.

    Returns
    -------
    pandas.DataFrame
        One row per combination: the parameters, the paper's NMSE and the
        skill score on ``val``, and the fit time (of a fresh fit: a grown
        forest's includes the trees it was grown from); sorted best first.
    RandomForest
        With ``return_best``.
    """
    others = [k for k in grid if k != "n_estimators"]
    sizes = sorted(grid.get("n_estimators", [RandomForest().n_estimators]))
    groups = list(itertools.product(*(grid[k] for k in others)))
    bar = None
    if progress:
        bar = tqdm(total=len(groups) * len(sizes), desc="tuning")
    rows, best = [], None
    for values in groups:
        params = dict(zip(others, values))
        model, seconds = None, 0.0
        for n in sizes:
            if model is None:
                model = RandomForest(seed=seed, n_jobs=n_jobs, n_estimators=n,
                                     **params).fit_windows(train)
            else:
                model = model.grown(n, train)
            seconds += model.metadata["fit_seconds"]
            pred = model.predict(val.past)
            row = {**params, "n_estimators": n, "nmse": metrics.nmse(val.future, pred),
                   "skill": metrics.skill_score(val.future, pred, val.current),
                   "fit_seconds": seconds}
            rows.append(row)
            if return_best and (best is None or row["nmse"] < best[0]):
                best = (row["nmse"], model)
            if bar is not None:
                bar.update(1)
    if bar is not None:
        bar.close()
    columns = [k for k in grid] + ["nmse", "skill", "fit_seconds"]
    table = pd.DataFrame(rows)[columns].sort_values("nmse", ignore_index=True, kind="stable")
    return (table, best[1]) if return_best else table
