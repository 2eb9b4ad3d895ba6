"""The shared set-up of the navigation experiments, by name.

The notebooks and ``crowdnav evaluate`` build the same objects: the replayed
scene, the held-out episodes, a predictor and a policy.  This module builds
them from short names, so a notebook cell and a command line give the same
result for the same arguments.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from crowdnav import authors, data, ladder, splits
from crowdnav.cache import (
    atomic_write,
    load_or_rebuild,
    load_pickle,
    lock,
    save_pickle,
    source_digest,
)
from crowdnav.sim import EpisodeSet, Scene
from crowdnav.training import manifest

__all__ = ["AUTHORS_LOOP_SIZES", "GRID_SACADRL_BUDGETS", "PREDICTORS", "CNNTraining",
           "authors_loops", "behavior_cnns", "cnn_path",
           "extension_class", "forest_path", "grid_policy_path", "grid_sacadrl",
           "held_out_episodes", "load_extension", "load_scene", "make_predictor",
           "start_behavior_cnns", "time_split"]

PREDICTORS = ("perfect", "baseline", "constant-velocity", "random-forest", "behavior-cnn",
              "none")


def _model_path(kind: str, protocol: str | None, smoke: bool, suffix: str):
    # Smoke models apart, so a quick run never replaces a full-scale model.
    name = kind + (f"_{protocol.replace(' ', '_')}" if protocol else "")
    return data.models_dir() / f"{name}{'_smoke' if smoke else ''}{suffix}"


def forest_path(protocol: str = "time split", smoke: bool = False):
    """Where notebook 03 saves its random forest for a protocol."""
    return _model_path("random_forest", protocol, smoke, ".joblib")


def cnn_path(protocol: str = "time split", smoke: bool = False):
    """Where notebook 03 saves its Behavior-CNN for a protocol."""
    return _model_path("behavior_cnn", protocol, smoke, ".pt")


def grid_policy_path(smoke: bool = False):
    """Where notebook 04 saves the trained Grid-SA-CADRL."""
    return _model_path("grid_sacadrl", None, smoke, ".pt")


def behavior_cnns(windows: dict, params: dict, seed: int = 0, smoke: bool = False,
                  digest: str = "", n_jobs: int = 1) -> dict:
    """Notebook 03's Behavior-CNN for each protocol, from the model cache when it is there.

    A network trained before on the same number of windows of the same
    annotations with the same parameters is loaded; the others are trained
    (:meth:`~crowdnav.predictors.BehaviorCNN.fit_windows`, one thread each),
    the protocols side by side in ``n_jobs`` processes, and saved.
    :func:`start_behavior_cnns` does the same in the background.

    Parameters
    ----------
    windows : dict
        ``{protocol: {"train": Windows, "val": Windows, ...}}``.
    params : dict
        :class:`~crowdnav.predictors.BehaviorCNN` parameters (``seed`` apart).
    seed, smoke, digest, n_jobs
        ``digest``: the annotations' (``Trajectories.digest``).

    Returns
    -------
    dict of str to BehaviorCNN
    """
    return start_behavior_cnns(windows, params, seed, smoke, digest, n_jobs).result()


class CNNTraining:
    """Behavior-CNNs training in worker processes (:func:`start_behavior_cnns`);
    :meth:`result` waits for them, saves them and returns every protocol's."""

    def __init__(self, order, loaded: dict, futures: dict, executor, smoke: bool):
        self._order, self._models, self._futures = list(order), dict(loaded), futures
        self._executor, self._smoke = executor, smoke

    def result(self) -> dict:
        for name, future in self._futures.items():
            model = future.result()
            _save(model, cnn_path(name, self._smoke))
            self._models[name] = model
        self._futures = {}
        if self._executor is not None:
            self._executor.shutdown()
            self._executor = None
        return {name: self._models[name] for name in self._order}


def start_behavior_cnns(windows: dict, params: dict, seed: int = 0, smoke: bool = False,
                        digest: str = "", n_jobs: int = 1) -> CNNTraining:
    """:func:`behavior_cnns`, with the training started in ``n_jobs`` worker processes
    and left to run: the caller goes on (notebook 03 fits its forests meanwhile) and
    collects the networks with :meth:`CNNTraining.result`.  With ``n_jobs`` 1 the
    networks are trained here, before it returns."""
    from crowdnav.predictors import BehaviorCNN

    loaded, todo = {}, []
    for name, parts in windows.items():
        path = cnn_path(name, smoke)
        wanted = {"n_windows": len(parts["train"]), "annotation_digest": digest,
                  "params": BehaviorCNN(seed=seed, **params)._params}
        # Stale metadata (ValueError) retrains quietly; an unreadable file retrains
        # with one warning naming it.
        model = load_or_rebuild(path, lambda p, w=wanted: BehaviorCNN.load(p, expect=w),
                                lambda: None, expected=(FileNotFoundError, ValueError))
        if model is None:
            todo.append(name)
        else:
            loaded[name] = model
    args = {name: (params, seed, windows[name]["train"], windows[name]["val"], digest)
            for name in todo}
    jobs = min(int(n_jobs), len(todo))
    if jobs <= 1:
        from concurrent.futures import Future

        fitted = {name: Future() for name in args}
        for name, a in args.items():
            fitted[name].set_result(_fit_cnn(*a))
        return CNNTraining(windows, loaded, fitted, None, smoke)
    # A pool of its own, not joblib's reusable one, which a later joblib call
    # could resize under the running trainings.
    from joblib.externals.loky import ProcessPoolExecutor

    executor = ProcessPoolExecutor(max_workers=jobs)
    futures = {name: executor.submit(_fit_cnn, *a) for name, a in args.items()}
    return CNNTraining(windows, loaded, futures, executor, smoke)


def _fit_cnn(params, seed, train, val, digest):
    from crowdnav.predictors import BehaviorCNN

    return BehaviorCNN(seed=seed, **params).fit_windows(train, val, digest=digest)


GRID_SACADRL_BUDGETS = {False: (1000, 4000), True: (4, 8)}
"""Training episodes of the two Grid-SA-CADRL rows, full and smoke: the
paper's budget (1000) and a longer run."""


def grid_sacadrl(scene: Scene, smoke: bool = False, seed: int = 0, data_home=None,
                 progress: bool = False):
    """Grid-SA-CADRL as notebook 04 trains it, taken from the model cache when it is there.

    Trained with :func:`crowdnav.policies.grid_cadrl.train_grid_sacadrl` on
    1000 episodes that start in the time split's training window (seed
    ``seed + 1``), scored every 250 episodes on 100 validation episodes of
    the validation window (seed ``seed + 2``), with snapshots at both
    budgets of :data:`GRID_SACADRL_BUDGETS`.  Weights saved with the same
    training metadata are loaded instead.  A lock next to the weights makes
    a second process wait for a training in progress (``crowdnav
    reproduce`` starts this one early, beside notebooks 01-03) and then load
    its weights, rather than train them again.

    Returns
    -------
    policies : dict of int to GridSACADRLPolicy
        By training episodes.
    log : pandas.DataFrame
        The training log (see ``train_grid_sacadrl``).
    validation : EpisodeSet
    """
    import pandas as pd

    from crowdnav.policies.grid_cadrl import (
        MODEL_FORMAT,
        GridSACADRLPolicy,
        snapshot_path,
        train_grid_sacadrl,
    )

    budgets = GRID_SACADRL_BUDGETS[bool(smoke)]
    split = time_split(data_home)
    training = EpisodeSet.generate(scene, 1000, seed=seed + 1, window=split.window("train"))
    validation = EpisodeSet.generate(scene, 12 if smoke else 100, seed=seed + 2,
                                     window=split.window("val"))
    weights = grid_policy_path(smoke)
    wanted = {"seed": seed, "episodes_seed": seed + 1, "validation_seed": seed + 2,
              "format": MODEL_FORMAT, "algorithm": "PPO (stable-baselines3)"}
    with lock(weights.with_suffix(".lock")):
        def saved(_):
            policies = {n: load_or_rebuild(snapshot_path(weights, n),
                                           lambda p, n=n: GridSACADRLPolicy.load(
                                               p, expect={**wanted, "n_episodes": n}),
                                           lambda: None, (FileNotFoundError, ValueError))
                        for n in budgets}
            if None in policies.values():
                return None
            return policies, pd.read_csv(weights.with_suffix(".csv"))

        # A corrupt snapshot or log (a save cut short by an older version) is
        # retrained with one warning naming it, never fatal on every later run.
        found = load_or_rebuild(weights.with_suffix(".csv"), saved, lambda: None,
                                expected=(FileNotFoundError, ValueError))
        if found is not None:
            return (*found, validation)
        prefix = data.get_data_home(data_home) / "cadrl_ros" / "network_01900000"
        policies, log = train_grid_sacadrl(
            scene, training, prefix, n_episodes=budgets[1], validation=validation,
            snapshots=[budgets[0]], validate_every=2 if smoke else 250, seed=seed,
            n_steps=32 if smoke else 256,  # smoke: PPO updates within its few episodes
            progress=progress)
        for n, policy in policies.items():
            _save(policy, snapshot_path(weights, n))
        _save(policies[budgets[1]], weights)  # the one notebook 05 loads
        # The log last: its presence says the weights beside it are complete.
        with atomic_write(weights.with_suffix(".csv")) as tmp:
            log.to_csv(tmp, index=False)
    return policies, log, validation


AUTHORS_LOOP_SIZES = {False: (0, 0), True: (12, 40)}
"""Notebook 05's runs of the authors' loop, full and smoke: how many of the
authors' 975 episodes and of their generator's 2,772 candidates (0: all)."""

AUTHORS_LOOPS_FORMAT = 1
"""Saved runs' format (see :func:`authors_loops`)."""


def authors_loops(smoke: bool = False, seed: int = 0, data_home=None, n_jobs: int = 1):
    """Notebook 05's runs of the authors' own loop, from the cache when they are there.

    :func:`crowdnav.ladder.loop_records` (rungs 0-6 on the first episodes of
    the authors' 975) and :func:`crowdnav.ladder.unfiltered_records` (rung 0
    on their generator's candidates), at the sizes of
    :data:`AUTHORS_LOOP_SIZES`.  They need nothing but the data and crowdnav's
    code, so ``crowdnav reproduce`` starts them in a background process at the
    lowest priority when the run begins: they take the processor time that
    notebooks 01-04 leave idle, and notebook 05 waits (a lock) for what is
    left, then loads them.  Runs saved with the same sizes, seed, data and
    crowdnav source are loaded; anything else is run again.

    Returns
    -------
    loop : dict
        ``{(rung, robot): records}``.
    unfiltered : dict
        ``{robot: records}``.
    """
    n_authors, n_candidates = AUTHORS_LOOP_SIZES[bool(smoke)]
    path = _model_path("authors_loops", None, smoke, ".pkl")
    key = {"format": AUTHORS_LOOPS_FORMAT, "seed": int(seed), "n_authors": n_authors,
           "n_candidates": n_candidates, "code": source_digest(),
           "data": authors.data_digest(data_home)}
    def load(p):
        saved = load_pickle(p)
        if not isinstance(saved, dict) or saved.get("key") != key:
            raise ValueError("saved for other sizes, seed, data or code")
        return saved["loop"], saved["unfiltered"]

    def run():
        loop = ladder.loop_records(data_home=data_home,
                                   episodes=range(n_authors) if n_authors else None,
                                   n_jobs=n_jobs)
        unfiltered = ladder.unfiltered_records(data_home=data_home, n=n_candidates or None,
                                               n_jobs=n_jobs, seed=seed)
        # Whole or not at all, behind a digest: a damaged file is never read as runs.
        save_pickle({"key": key, "loop": loop, "unfiltered": unfiltered}, path)
        return loop, unfiltered

    with lock(path.with_suffix(".lock")):
        # None yet, stale or damaged (the digest): run them; unreadable
        # otherwise: run them, with one warning.
        return load_or_rebuild(path, load, run, expected=(FileNotFoundError, ValueError))


def _save(model, path) -> None:
    """``model.save`` into a temporary file beside ``path``, then renamed: an
    interrupted save never leaves a file a later run would load as trained."""
    with atomic_write(path, suffix=Path(path).suffix) as tmp:
        model.save(tmp)


def load_model(load, path, kind: str, notebook: str, given: bool = False):
    """``load(path)``, or one clear error naming the file and how to fix it.

    Parameters
    ----------
    load : callable
        The model class's loader.
    path : path-like
    kind : str
        Named in the message (``"random-forest"``).
    notebook : str
        The notebook that trains it.
    given : bool
        ``path`` came from the user (``--model``) rather than the model cache.

    Raises
    ------
    FileNotFoundError, ValueError
        One line each, naming ``path``.
    """
    path = Path(path)
    fix = ("pass the file a model's save() wrote" if given else
           f"delete it and run `crowdnav reproduce --only {notebook}` to train it again")
    if path.is_dir():
        raise ValueError(f"--model {path} is a folder; pass the model file itself")
    if not path.exists():
        if given:
            raise FileNotFoundError(f"--model {path} does not exist")
        _trained(path, notebook)
    try:
        return load(path)
    except (KeyboardInterrupt, SystemExit):
        raise
    except Exception as err:  # noqa: BLE001 -- whatever the loader's library raises
        reason = f"{type(err).__name__}: {err}".splitlines()[0][:160]
        raise ValueError(f"{path} is not a usable {kind} model ({reason}); {fix}") from None


def _trained(path, notebook: str):
    if not path.exists():
        raise FileNotFoundError(
            f"no trained model at {path}; run `crowdnav reproduce --only {notebook}` "
            "(it trains and saves it)"
        )
    return path


def load_scene(data_home=None) -> Scene:
    """Everyone in the recording, gap-filled, on the default walkable mask."""
    return Scene(data.load_grand_central(data_home, min_length=1))


def time_split(data_home=None) -> splits.TimeSplit:
    annotated = data.load_grand_central(data_home, min_length=1, fill_gaps="none")
    return splits.TimeSplit.from_recording(annotated)


def held_out_episodes(scene: Scene, n: int = 1000, seed: int = 0, data_home=None,
                      progress: bool = False) -> EpisodeSet:
    """``n`` episodes starting in the time split's test window (docs/design.md, "Splits")."""
    return EpisodeSet.generate(scene, n, seed=seed, window=time_split(data_home).window("test"),
                               progress=progress)


def make_predictor(name: str, scene: Scene, data_home=None, model_path=None, radius: int = 1):
    """A fitted predictor by name (see :data:`PREDICTORS`); None for ``"none"``.

    ``random-forest`` loads the forest notebook 03 fitted on the time split
    (:func:`forest_path`), ``behavior-cnn`` the pinned network of ``models/``
    (its sha256 checked), or either ``model_path``.
    """
    from crowdnav.predictors import (
        Baseline,
        BehaviorCNN,
        ConstantVelocity,
        Perfect,
        Predictor,
        RandomForest,
    )

    if name == "perfect":
        return Perfect().fit(scene.trajectories)
    if name == "baseline":
        return Baseline(radius=radius)
    if name == "constant-velocity":
        return ConstantVelocity()
    if name == "random-forest":
        return load_model(RandomForest.load, model_path or forest_path("time split"),
                          name, "03", given=model_path is not None)
    if name == "behavior-cnn":  # the pinned one of models/ unless a file is given
        return load_model(BehaviorCNN.load, model_path or manifest.verify_file(
            "behavior_cnn_time_split"), name, "03", given=model_path is not None)
    if name == "none":
        return None
    if ":" in name:
        predictor = load_extension(name)
        if not isinstance(predictor, Predictor):
            raise ValueError(f"{name} is a policy, not a predictor; pass it as --policy")
        return predictor
    raise ValueError(f"unknown predictor {name!r}; known: {', '.join(PREDICTORS)}, "
                     "or module:ClassName")


def load_extension(spec: str):
    """A predictor or policy of your own, from ``"module:ClassName"``.

    ``module`` is imported (the current folder is searched first, so a file
    ``my_predictor.py`` beside you is found) and ``ClassName()`` is called
    with no arguments: a learned predictor loads or trains its model in its
    constructor.

    Returns
    -------
    crowdnav.predictors.Predictor or crowdnav.policies.Policy
    """
    cls = extension_class(spec)
    _pickle_by_value(sys.modules[cls.__module__])
    try:
        return cls()
    except (KeyboardInterrupt, SystemExit):
        raise
    except Exception as err:  # noqa: BLE001 -- the extension's own failure, named
        raise ValueError(f"{spec}() failed: {_one_line(err)}") from err


def extension_class(spec: str) -> type:
    """The class ``"module:ClassName"`` names, imported but not constructed
    (constructing may train a model), so that a typo is caught at once.

    Raises
    ------
    ValueError
        When the module does not import, or has no such Predictor or Policy.
    """
    import importlib
    import os

    from crowdnav.policies import Policy
    from crowdnav.predictors import Predictor

    module_name, _, class_name = spec.partition(":")
    if not module_name or not class_name:
        raise ValueError(f"an extension is given as 'module:ClassName', got {spec!r}")
    if os.getcwd() not in sys.path:
        sys.path.insert(0, os.getcwd())
    try:
        module = importlib.import_module(module_name)
    except ImportError as err:
        raise ValueError(f"cannot import {module_name!r} for {spec!r}: {err}") from err
    except SyntaxError as err:
        raise ValueError(f"cannot import {module_name!r} for {spec!r}: a syntax error in "
                         f"{err.filename}, line {err.lineno}: {err.msg}") from err
    except Exception as err:  # noqa: BLE001 -- the module's own code raised while importing
        raise ValueError(f"cannot import {module_name!r} for {spec!r}: importing it raised "
                         f"{_one_line(err)}") from err
    cls = getattr(module, class_name, None)
    if cls is None:
        raise ValueError(f"{module_name!r} has no {class_name!r}")
    if not (isinstance(cls, type) and issubclass(cls, (Predictor, Policy))):
        raise ValueError(f"{spec} is neither a crowdnav Predictor nor a Policy subclass")
    return cls


def _one_line(err: BaseException) -> str:
    """``Type: message``, first line only: a one-line error for the command line."""
    text = str(err).strip().splitlines()
    return f"{type(err).__name__}: {text[0][:200]}" if text else type(err).__name__


def _pickle_by_value(module) -> None:
    """Send the module's code along with its objects, so that worker processes
    (loky's, which may have started before the module was found, or a Dask
    cluster's) need not be able to import it."""
    import cloudpickle  # what loky and Dask serialise with

    cloudpickle.register_pickle_by_value(module)


def episodes_by_name(name: str, scene: Scene, n: int, seed: int, data_home=None,
                     progress: bool = False) -> EpisodeSet:
    """``"held-out"`` (generated), ``"authors"`` (gen_paths.npy) or a CSV path."""
    if name == "held-out":
        return held_out_episodes(scene, n, seed, data_home, progress)
    if name == "authors":
        episodes = EpisodeSet.from_authors(data_home, scene)
        return episodes.head(n) if n else episodes
    path = Path(name)
    if path.suffix == ".csv" and path.is_file():
        return EpisodeSet.load(path, scene)
    raise ValueError(f"--episodes must be 'held-out', 'authors' or an episode CSV, got {name!r}")


def summary_line(summary: dict) -> str:
    keys = ["episodes", "delay (%)", "mean delay per episode (%)", "success rate", "timeouts",
            "SR", "SP", "MRP", "held", "swaps"]
    return "  ".join(f"{k}={summary[k]:.4g}" if isinstance(summary[k], float)
                     and not np.isnan(summary[k]) else f"{k}={summary[k]}" for k in keys)
