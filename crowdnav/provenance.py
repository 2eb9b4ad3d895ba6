"""What made a saved evaluation: the provenance every saved record states, and its check.

An evaluation's records depend on the policy (its class, its parameters and
its predictor's), on the model file it loaded, on crowdnav's code, on the
episodes, on the scene replayed, on the seed and on the step cap.  A saved
record file states all of them (:func:`of`), and whoever takes saved records
back instead of evaluating again (notebook 05 taking notebook 04's, the
background jobs of :mod:`crowdnav.prerun`) compares them with what it would
evaluate now (:func:`mismatch`): any difference, or a file that states no
provenance, means evaluate again, with one line saying why.  So a retrained
model never shows its predecessor's numbers, and one robot's records copied
over another's are recomputed, not shown under the other's name.

A record CSV keeps its columns as :func:`crowdnav.evaluate.evaluate` returns
them and states its provenance in one first line, ``# crowdnav records
{json}``; ``pandas.read_csv(path, comment="#")`` reads the records alone.
"""

from __future__ import annotations

import functools
import hashlib
import inspect
import io
import json
import os
import sys
from pathlib import Path

import numpy as np
import pandas as pd

from crowdnav import cache
from crowdnav.sim import DEFAULT_STEP_CAP

__all__ = ["FORMAT", "HEADER", "describe", "episodes_digest", "file_sha256", "mismatch",
           "model_sha256", "of", "parts_digest", "read_records", "save_records", "scene_digest",
           "stamp", "stamping", "write_records"]

FORMAT = 1
"""Of the provenance a record file states."""

HEADER = "# crowdnav records "
"""How a record CSV's first line starts; the provenance as JSON follows."""

_SIMPLE = (bool, int, float, str, type(None))


file_sha256 = cache.file_sha256
"""SHA-256 of a file's bytes (:func:`crowdnav.cache.file_sha256`)."""


def stamp(model, path: os.PathLike | str):
    """``model``, marked with the sha256 of the file it was loaded from
    (``model_sha256``), which :func:`of` then states; returns ``model``."""
    model.model_sha256 = file_sha256(path)
    return model


def stamping(load):
    """A ``load(cls, path, ...)`` classmethod's function whose result is :func:`stamp`-ed.

    :class:`~crowdnav.predictors.base.Forecaster` and
    :class:`~crowdnav.policies.Policy` wrap every subclass's ``load`` with it,
    so that any model loaded from a file, today's or an extension's, states
    which file.
    """
    @functools.wraps(load)
    def loaded(cls, path, *args, **kwargs):
        model = load(cls, path, *args, **kwargs)
        if model is not None and isinstance(path, (str, os.PathLike)) and Path(path).is_file():
            try:
                stamp(model, path)
            except AttributeError:  # a model that takes no attributes states no file
                pass
        return model

    loaded.stamps_model_file = True
    return loaded


def wrap_load(cls) -> None:
    """Wrap ``cls.load`` with :func:`stamping`, when ``cls`` defines one."""
    load = vars(cls).get("load")
    if isinstance(load, classmethod) and not getattr(load.__func__, "stamps_model_file", False):
        cls.load = classmethod(stamping(load.__func__))


def _qualname(obj) -> str:
    cls = type(obj)
    return f"{cls.__module__}.{cls.__qualname__}"


def _value(value) -> str:
    if isinstance(value, _SIMPLE):
        return repr(value)
    if isinstance(value, tuple) and all(isinstance(v, _SIMPLE) for v in value):
        return repr(value)
    if hasattr(value, "occupancy") or hasattr(value, "predict"):
        return describe(value)
    return type(value).__name__


def _params(obj) -> list[tuple[str, object]]:
    """``obj``'s ``__init__`` parameters kept as attributes of their name
    (scikit-learn's convention), in the signature's order."""
    if type(obj).__init__ is object.__init__:
        return []
    try:
        signature = inspect.signature(type(obj).__init__)
    except (TypeError, ValueError):
        return []
    out = []
    for param in list(signature.parameters.values())[1:]:
        if param.kind in (param.VAR_POSITIONAL, param.VAR_KEYWORD):
            continue
        if hasattr(obj, param.name):
            out.append((param.name, getattr(obj, param.name)))
    return out


def describe(obj) -> str:
    """What a policy or predictor is, in one string: its class with its module,
    and its ``__init__`` parameters (a predictor's ``model_params``).

    A :class:`~crowdnav.predictors.Precomputed` table states the predictor it
    was made of (``source``), so that D* Lite with a table and D* Lite with
    that predictor describe alike: they give the same records.
    """
    if obj is None:
        return "None"
    source = getattr(obj, "source", None)
    if isinstance(source, str):
        return source
    if hasattr(obj, "model_params"):
        try:
            params = list(obj.model_params().items())
        except AttributeError:
            params = _params(obj)
    else:
        params = _params(obj)
    shown = ", ".join(f"{k}={_value(v)}" for k, v in params if k not in ("data_home",))
    return f"{_qualname(obj)}({shown})"


def model_sha256(obj) -> str | None:
    """The sha256 of the model file ``obj`` (a policy) or its predictor was
    loaded from (:func:`stamp`), or None for one that loaded no file."""
    for part in (obj, getattr(obj, "predictor", None), getattr(obj, "oracle", None)):
        sha = getattr(part, "model_sha256", None)
        if isinstance(sha, str):
            return sha
    predictor = getattr(obj, "predictor", None)
    if predictor is not None and predictor is not obj:
        return model_sha256(predictor)
    return None


def parts_digest(*parts) -> str:
    """SHA-256 of ``parts`` in order: an array by its bytes, anything else by its ``repr``."""
    h = hashlib.sha256()
    for part in parts:
        h.update(np.ascontiguousarray(part).tobytes() if isinstance(part, np.ndarray)
                 else repr(part).encode())
    return h.hexdigest()


def episodes_digest(episodes) -> str:
    """SHA-256 of an episode set's episodes: start steps, start and goal cells,
    optimal steps and which grid they are on."""
    return parts_digest(np.asarray(episodes.start_step), np.asarray(episodes.start),
                   np.asarray(episodes.goal), np.asarray(episodes.optimal_steps),
                   bool(episodes.open_grid))


def scene_digest(scene) -> str:
    """SHA-256 of what a scene replays: the annotations' digest, the recording's
    length, whether anyone is on the floor, and the walkable mask."""
    return parts_digest(scene.trajectories.digest, len(scene.trajectories.step), scene.walkable)


def of(policy, scene, episodes, seed: int = 0, step_cap: int = DEFAULT_STEP_CAP) -> dict:
    """The provenance of :func:`~crowdnav.evaluate.evaluate` of ``policy`` on
    ``episodes`` of ``scene`` with ``seed`` and ``step_cap``.

    Returns
    -------
    dict
        ``format``; ``policy`` (:func:`describe`); ``model_sha256`` (of the model
        file used, or None); ``code`` (:func:`crowdnav.cache.source_digest`);
        ``episodes`` (:func:`episodes_digest`) and ``n_episodes``; ``scene``
        (:func:`scene_digest`); ``seed``; ``step_cap``.
    """
    return {"format": FORMAT, "policy": describe(policy), "model_sha256": model_sha256(policy),
            "code": cache.source_digest(), "episodes": episodes_digest(episodes),
            "n_episodes": len(episodes), "scene": scene_digest(scene), "seed": int(seed),
            "step_cap": int(step_cap)}


_WHAT = {"policy": "another policy", "model_sha256": "another model file",
         "code": "other code", "episodes": "other episodes", "n_episodes": "other episodes",
         "scene": "another scene", "seed": "another seed", "step_cap": "another step cap",
         "format": "another provenance format"}


def mismatch(saved, expected: dict) -> str | None:
    """Why saved records with provenance ``saved`` are not those ``expected``
    describes, in a few words; None when they are.

    Every field of ``expected`` is compared; provenance that is missing or is
    not a mapping never matches.
    """
    if not isinstance(saved, dict) or "format" not in saved:
        return "it states no provenance"
    if saved["format"] != expected.get("format"):
        return "it states its provenance in another format (saved by older code)"
    differ = [key for key in expected if saved.get(key) != expected[key]]
    if not differ:
        return None
    if "policy" in differ:
        return f"made by {saved.get('policy')}, not {expected['policy']}"
    reasons = dict.fromkeys(_WHAT.get(key, key) for key in differ)
    return "made with " + ", ".join(reasons)


def write_records(records: pd.DataFrame, path: os.PathLike | str, provenance: dict) -> Path:
    """Write ``records`` as CSV to ``path`` atomically, its provenance in the first line."""
    body = io.StringIO()
    records.to_csv(body, index=False)
    return cache.write_text(path, HEADER + json.dumps(provenance, sort_keys=True) + "\n"
                            + body.getvalue())


def save_records(records: pd.DataFrame, path: os.PathLike | str, policy, scene, episodes,
                 seed: int = 0, step_cap: int = DEFAULT_STEP_CAP) -> Path:
    """:func:`write_records` of the records of ``policy`` on ``episodes``, with
    their provenance (:func:`of`): how notebook 04 saves the records notebook 05
    takes back."""
    return write_records(records, path, of(policy, scene, episodes, seed, step_cap))


def read_records(path: os.PathLike | str) -> tuple[pd.DataFrame, dict | None]:
    """The records of a CSV :func:`write_records` wrote, and the provenance it
    states (None for a file without, such as an older one).

    Raises
    ------
    FileNotFoundError
        When there is no file.
    ValueError
        When it is not a CSV, or its provenance line is not JSON.
    """
    with open(path, encoding="utf-8") as file:
        try:
            first = file.readline()
            provenance = None
            if first.startswith(HEADER):
                try:
                    provenance = json.loads(first[len(HEADER):])
                except json.JSONDecodeError as err:
                    raise ValueError(f"{path}: its provenance line is not JSON ({err.msg})"
                                     ) from None
            else:
                file.seek(0)
            records = pd.read_csv(file)
        # Not text at all fails as early as the first line.
        except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as err:
            raise ValueError(f"{path}: not a records CSV ({type(err).__name__})") from None
    return records, provenance


def say_recomputed(what: str, why: str) -> None:
    """The one line that says saved records are not taken, and why: ``what``
    is what is done instead (``"evaluating D* Lite + Perfect"``)."""
    print(f"crowdnav: {what} again: {why}", file=sys.stderr)
