"""Where the model cache keeps each trained model, and loading one with a clear error.

The folder is :func:`crowdnav.data.models_dir` (``$CROWDNAV_MODELS``, else
``models/`` in the cache); every file in it carries the metadata it was
trained with (:func:`crowdnav.cache.save_model`), so a stale one is
recognised and rebuilt (:func:`crowdnav.cache.cached`).  Smoke models sit
apart, so a quick run never replaces a full-scale one.
"""

from __future__ import annotations

from pathlib import Path

from crowdnav.data import models_dir

__all__ = ["cnn_path", "forest_path", "grid_policy_path", "load_model", "model_path"]


def model_path(kind: str, protocol: str | None = None, smoke: bool = False,
               suffix: str = ".pt") -> Path:
    """``models_dir() / kind[_protocol][_smoke]suffix``."""
    name = kind + (f"_{protocol.replace(' ', '_')}" if protocol else "")
    return models_dir() / f"{name}{'_smoke' if smoke else ''}{suffix}"


def forest_path(protocol: str = "time split", smoke: bool = False) -> Path:
    """Where notebook 03 saves its random forest for a protocol."""
    return model_path("random_forest", protocol, smoke, ".joblib")


def cnn_path(protocol: str = "time split", smoke: bool = False) -> Path:
    """Where notebook 03 saves its Behavior-CNN for a protocol."""
    return model_path("behavior_cnn", protocol, smoke, ".pt")


def grid_policy_path(smoke: bool = False) -> Path:
    """Where notebook 04 saves the trained Grid-SA-CADRL."""
    return model_path("grid_sacadrl", None, smoke, ".pt")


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
        raise FileNotFoundError(
            f"no trained model at {path}; run `crowdnav reproduce --only {notebook}` "
            "(it trains and saves it)")
    try:
        return load(path)
    except (KeyboardInterrupt, SystemExit):
        raise
    except Exception as err:  # noqa: BLE001 -- whatever the loader's library raises
        reason = f"{type(err).__name__}: {err}".splitlines()[0][:320]
        raise ValueError(f"{path} is not a usable {kind} model ({reason}); {fix}") from None
