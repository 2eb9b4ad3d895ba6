"""The shared set-up of the navigation experiments, by name.

The notebooks and ``crowdnav evaluate`` build the same objects: the replayed
scene, the held-out episodes, a predictor and a policy.  This module builds
them from short names, so a notebook cell and a command line give the same
result for the same arguments.  Where the models are kept is
:mod:`crowdnav.models`; the retrained models, :mod:`crowdnav.pinned`; the
cached runs of the authors' loop, :func:`crowdnav.ladder.authors_loops`.
"""

from __future__ import annotations

import importlib
import os
import sys
from pathlib import Path

from crowdnav import predictors
from crowdnav.episodes import EpisodeSet
from crowdnav.ladder import AUTHORS_LOOP_SIZES, authors_loops
from crowdnav.models import cnn_path, forest_path, load_model
from crowdnav.pinned import retrained_grid_sacadrl as grid_sacadrl
from crowdnav.policies import Policy
from crowdnav.predictors import Baseline, ConstantVelocity, Perfect, Predictor, RandomForest
from crowdnav.sim import Scene, load_scene
from crowdnav.splits import time_split
from crowdnav.training import manifest
from crowdnav.training.social_gru import pinned_social_gru

__all__ = ["PREDICTORS", "episodes_by_name", "extension_class", "held_out_episodes",
           "load_extension", "load_extensions", "load_scene", "make_predictor", "time_split",
           # Where the notebooks and ``crowdnav reproduce`` have always found them:
           "AUTHORS_LOOP_SIZES", "authors_loops", "cnn_path", "forest_path", "grid_sacadrl"]

PREDICTORS = ("perfect", "baseline", "constant-velocity", "random-forest", "behavior-cnn",
              "social-gru", "none")


def held_out_episodes(scene: Scene, n: int = 1000, seed: int = 0, data_home=None,
                      progress: bool = False) -> EpisodeSet:
    """``n`` episodes starting in the time split's test window (docs/design.md, "Splits")."""
    return EpisodeSet.generate(scene, n, seed=seed, window=time_split(data_home).window("test"),
                               progress=progress)


def make_predictor(name: str, scene: Scene, data_home=None, model_path=None,
                   radius: int | None = None):
    """A fitted predictor by name (see :data:`PREDICTORS`); None for ``"none"``.

    ``random-forest`` loads the forest notebook 03 fitted on the time split
    (:func:`forest_path`), ``behavior-cnn`` the pinned network of ``models/``
    (its sha256 checked), or either ``model_path``.  ``radius`` is the
    baseline's block radius (default 1); given with another predictor, which
    has none, it is refused rather than ignored.
    """
    if radius is not None and name != "baseline":
        raise ValueError(f"a radius applies only to the baseline predictor; {name!r} has none "
                         "(leave --radius out)")
    if name == "perfect":
        return Perfect().fit(scene.trajectories)
    if name == "baseline":
        return Baseline(radius=1 if radius is None else radius)
    if name == "constant-velocity":
        return ConstantVelocity()
    if name == "random-forest":
        return load_model(RandomForest.load, model_path or forest_path("time split"),
                          name, "03", given=model_path is not None)
    if name == "behavior-cnn":  # the pinned one of models/ unless a file is given
        return load_model(predictors.BehaviorCNN.load, model_path or manifest.verify_file(
            "behavior_cnn_time_split"), name, "03", given=model_path is not None)
    if name == "social-gru":  # not in the paper: the pinned seed 0 of models/
        return pinned_social_gru("time split", 0, scene)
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
    constructor.  Its ``name`` becomes ``spec``, so that its rows in a table
    carry its module and cannot pass for a built-in's (a class named
    ``"Perfect"`` is shown as ``D* Lite + module:ClassName``).  ``sys.exit``
    in its module or constructor is a ``ValueError`` saying so; an interrupt
    there is reported and goes on.

    Returns
    -------
    crowdnav.predictors.Predictor or crowdnav.policies.Policy
    """
    cls = extension_class(spec)
    _pickle_by_value(sys.modules[cls.__module__])
    try:
        extension = cls()
    except KeyboardInterrupt:
        print(f"crowdnav: interrupted in {spec}()", file=sys.stderr)
        raise
    except SystemExit as err:  # an extension does not end crowdnav without a word
        raise ValueError(f"{spec}() called sys.exit({err.code!r})") from err
    except Exception as err:  # noqa: BLE001 -- the extension's own failure, named
        raise ValueError(f"{spec}() failed: {_one_line(err)}") from err
    # Its rows carry its module, so that a class named like a built-in ("Perfect")
    # cannot pass for it.
    try:
        extension.name = spec
    except AttributeError as err:
        raise ValueError(f"{spec}: its name cannot be set ({_one_line(err)})") from err
    return extension


def load_extensions(specs, taken=()) -> list:
    """:func:`load_extension` of each of ``specs``, whose row labels (their
    specs, ``module:ClassName``) must differ from each other and from the
    labels already ``taken`` (the built-in rows of a table).

    Raises
    ------
    ValueError
        In one line, naming a label given twice or taken.
    """
    taken, out = set(taken), []
    for spec in specs:
        if spec in taken:
            raise ValueError(f"{spec}: a row of that name is already in the table; each "
                             "extension is given once, under a name no built-in row has")
        taken.add(spec)
        out.append(load_extension(spec))
    return out


def extension_class(spec: str) -> type:
    """The class ``"module:ClassName"`` names, imported but not constructed
    (constructing may train a model), so that a typo is caught at once.

    Raises
    ------
    ValueError
        When the module does not import, or has no such Predictor or Policy.
    """
    module_name, _, class_name = spec.partition(":")
    if not module_name or not class_name:
        raise ValueError(f"an extension is given as 'module:ClassName', got {spec!r}")
    if os.getcwd() not in sys.path:
        sys.path.insert(0, os.getcwd())
    try:
        module = importlib.import_module(module_name)
    except KeyboardInterrupt:
        print(f"crowdnav: interrupted while importing {module_name!r} for {spec!r}",
              file=sys.stderr)
        raise
    except SystemExit as err:  # an extension does not end crowdnav without a word
        raise ValueError(f"cannot import {module_name!r} for {spec!r}: importing it called "
                         f"sys.exit({err.code!r})") from err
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
    import cloudpickle  # what loky and Dask serialise with; heavy, needed only here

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
