"""The deep-RL robots' evaluations of notebooks 04-06, run in the background from the
run's start.

GA3C-CADRL, the pinned Grid-SA-CADRL and ego-grid seeds, and GA3C-CADRL's control-loop
ablation are most of notebooks 04-06's processor time, and they need nothing a
notebook makes: the data, the pinned models of ``models/`` and cadrl_ros's checkpoint.
``crowdnav reproduce`` runs them (:func:`run_all`, last first) in a background process
from the run's start; each notebook then takes its records (:func:`records`) first to
last, waiting (a lock per record) for one under way, or evaluating it itself when the
job has not reached it.

A record is kept in the model cache under what makes it: the episodes, the scene (with
or without its pedestrians), the seed, the step cap, crowdnav's source, the pinned
models' MANIFEST and the data.  Anything else is evaluated again.  The records are
:func:`crowdnav.evaluate.evaluate`'s, whichever process ran them (it gives the same
records for any number of workers).
"""

from __future__ import annotations

import hashlib
import re

import numpy as np

from crowdnav import cache, data, experiment, pinned, provenance
from crowdnav.cache import load_pickle, save_pickle
from crowdnav.data import get_data_home
from crowdnav.evaluate import check_arguments, evaluate, saved_records
from crowdnav.policies import DStarLitePolicy
from crowdnav.predictors import precompute
from crowdnav.predictors.precomputed import steps_for
from crowdnav.sim import DEFAULT_STEP_CAP
from crowdnav.training import manifest

__all__ = ["FORMAT", "ablation_configs", "forecasts", "held_out_steps", "records", "run_all",
           "second_draw", "second_draw_robots", "sizes"]

FORMAT = 3
"""Saved records' format (3: their key states :func:`crowdnav.provenance.of`)."""


def sizes(smoke: bool) -> dict:
    """Notebooks 04 and 05's episode counts: held-out, the authors' (0: all 975), and the
    first of the authors' episodes in GA3C-CADRL's ablation."""
    return {"held-out": 12 if smoke else 1000, "authors": experiment.AUTHORS_LOOP_SIZES[smoke][0],
            "ablation": 4 if smoke else 300}


def second_draw(scene, n: int, seed: int = 0, data_home=None):
    """Notebook 05's second draw of held-out episodes: the same generator with seed
    ``seed + 1``, so that a row of Table I says how far it moves with the draw."""
    return experiment.held_out_episodes(scene, n, seed=seed + 1, data_home=data_home)


def second_draw_robots(grid_policies: dict) -> list:
    """The deep-RL rows evaluated on :func:`second_draw`: GA3C-CADRL and the first
    Grid-SA-CADRL seed trained to its stopping rule (the headline rows, one seed: the
    spread between seeds is notebook 04's)."""
    final = [name for name in grid_policies if "the paper's budget" not in name]
    return ["GA3C-CADRL", *final[:1]]


def held_out_steps(draws, scene, step_cap: int = DEFAULT_STEP_CAP) -> range:
    """Every step at which an episode of any of ``draws`` can ask for a forecast: one
    forecast table serves both draws of held-out episodes."""
    spans = [steps_for(d, scene, step_cap) for d in draws if len(d)]
    if not spans:
        return range(0)
    return range(min(s.start for s in spans), max(s.stop for s in spans))


def ablation_configs() -> dict:
    """Notebook 04's GA3C-CADRL control loops: each change of :data:`ABLATION` in turn,
    then the defaults with 1 and 10 decisions per step."""
    from crowdnav.policies.cadrl import ABLATION  # torch: seconds to import

    configs = dict(ABLATION)
    configs.update({f"defaults, {m} decision{'' if m == 1 else 's'} per step":
                    {"decisions_per_step": m} for m in (1, 10)})
    return configs


def _key(group: str, name: str, policy, scene, episodes, seed: int, step_cap: int) -> dict:
    """What a kept record states it was made of: :func:`crowdnav.provenance.of`
    (policy, model file, code, episodes, scene, seed, step cap), its group and
    name, and the pinned models' MANIFEST."""
    return {**provenance.of(policy, scene, episodes, seed, step_cap), "records": FORMAT,
            "group": group, "name": name, "models": _models_digest()}


def _path(group: str, name: str, smoke: bool):
    slug = re.sub(r"[^A-Za-z0-9]+", "_", f"{group} {name}").strip("_")
    if len(slug) > 120:  # cut, and told apart from the names that share its first 120
        slug = f"{slug[:108]}_{hashlib.sha256(slug.encode()).hexdigest()[:11]}"
    return data.models_dir() / "records" / f"{slug}{'_smoke' if smoke else ''}.pkl"


def records(group: str, name: str, policy, scene, episodes, smoke: bool = False,
            n_jobs: int = 1, seed: int = 0, step_cap: int = DEFAULT_STEP_CAP,
            keep: bool = True):
    """:func:`~crowdnav.evaluate.evaluate` of ``policy``, kept in the model cache as
    ``group``/``name``: loaded when it was evaluated there on the same episodes, scene,
    seed, code, pinned models and data, else evaluated and saved.

    A lock on the record makes a second caller (a notebook while the background
    job evaluates it) wait, then load.  With ``keep`` False (a policy trained in
    this run, which the pinned models do not name) it is only evaluated.
    """
    check_arguments(n_jobs=n_jobs, step_cap=step_cap, seed=seed)  # kept or not, refused alike
    if not keep:
        return evaluate(policy, scene, episodes, n_jobs=n_jobs, step_cap=step_cap, seed=seed)
    key = _key(group, name, policy, scene, episodes, seed, step_cap)
    return _kept(_path(group, name, smoke), key, lambda: evaluate(
        policy, scene, episodes, n_jobs=n_jobs, step_cap=step_cap, seed=seed),
        f"evaluating {group} / {name}")


def _models_digest() -> str:
    return hashlib.sha256((manifest.default_models_dir() / manifest.MANIFEST)
                          .read_bytes()).hexdigest()


ROUTINE = frozenset({"code", "format", "records"})
"""What a kept entry's key may differ in without a word when it is made again:
crowdnav's own code (every change of it remakes the whole cache, as the
model cache's stale entries are remade).  Any other difference (the policy,
its model file, the pinned models, the episodes, the scene, the seed, the
step cap) is said in one line."""


def _kept(path, key: dict, make, what: str):
    """``make()``, saved at ``path`` with ``key`` under a lock; loaded instead when
    ``path`` holds what was made under the same key.  An entry made under
    another key is made again, with one line saying why unless only the code
    changed (:data:`ROUTINE`); one without a key is never taken."""
    def load(p):
        saved = load_pickle(p)
        stated = saved.get("key") if isinstance(saved, dict) else None
        why = provenance.mismatch(stated, key)
        if why is not None:  # evaluated again by cache.cached
            if not isinstance(stated, dict) or {
                    k for k in key if stated.get(k) != key[k]} - ROUTINE:
                provenance.say_recomputed(what, f"{p} {why}")
            raise ValueError(why)
        return saved["value"]

    def run():
        value = make()
        save_pickle({"key": key, "value": value}, path)
        return value

    return cache.cached(path, load, run)


def forecasts(name: str, predictor, scene, steps, smoke: bool = False):
    """:func:`~crowdnav.predictors.precompute` of a pinned ``predictor`` over ``steps``,
    kept in the model cache as ``name`` like :func:`records` (the Behavior-CNN's table
    of each of notebook 05's episode sets: most of that notebook's forecasting)."""
    key = {"format": FORMAT, "name": name, "steps": provenance.parts_digest(np.asarray(steps)),
           "predictor": provenance.describe(predictor),
           "model_sha256": provenance.model_sha256(predictor),
           "scene": provenance.parts_digest(scene.trajectories.digest,
                                            len(scene.trajectories.step)),
           "code": cache.source_digest(), "models": _models_digest()}
    return _kept(_path("05 forecasts", name, smoke), key,
                 lambda: precompute(predictor, scene, steps), f"forecasting {name}")


def run_all(smoke: bool = False, seed: int = 0, n_jobs: int = 1, data_home=None) -> None:
    """Evaluate notebooks 04-06's deep-RL robots on the pinned models, and 05's
    Behavior-CNN forecasts, into the model cache (:func:`records`, :func:`forecasts`)."""
    # torch (seconds to import): only the job that runs the networks needs it.
    from crowdnav.policies.cadrl import ABLATION, SACADRLPolicy, load_ga3c_network
    from crowdnav.policies.grid_cadrl import GridNetwork, GridSACADRLPolicy

    check_arguments(n_jobs=n_jobs, seed=seed)
    n = sizes(smoke)
    scene = experiment.load_scene(data_home)
    held_out = experiment.held_out_episodes(scene, n["held-out"], seed=seed, data_home=data_home)
    authors = experiment.episodes_by_name("authors", scene, n["authors"], seed, data_home)
    prefix = get_data_home(data_home) / "cadrl_ros" / "network_01900000"
    ga3c = load_ga3c_network(prefix)
    grid = pinned.pinned_robots("grid-sacadrl")
    ego = pinned.pinned_robots("ego-grid", snapshots=False) if pinned.is_pinned("ego-grid") \
        else None
    robots = {"SA-CADRL (GA3C-CADRL checkpoint)": SACADRLPolicy(ga3c),
              "Grid-SA-CADRL, untrained": GridSACADRLPolicy(
                  GridNetwork(load_ga3c_network(prefix)).eval()),
              **grid.policies}
    empty = {"D* Lite": DStarLitePolicy(None),
             "GA3C-CADRL, control loop before": SACADRLPolicy(ga3c, **ABLATION[0][1]), **robots}
    ego_policies = ego.policies if ego else {}
    work = [("04 empty", name, policy, scene.without_pedestrians(), held_out)
            for name, policy in empty.items()]
    work += [("04 held-out", name, policy, scene, held_out)
             for name, policy in {**robots, **ego_policies}.items()]
    work += [("04 ablation", label, SACADRLPolicy(ga3c, **kwargs), scene,
              authors.head(n["ablation"])) for label, kwargs in ablation_configs().items()]
    work += [("05 authors", name, policy, scene, authors)
             for name, policy in {"GA3C-CADRL": SACADRLPolicy(ga3c), **grid.policies,
                                  **ego_policies}.items()]
    # Notebook 05 takes the second draw last: first in the list, the job's last.
    second = second_draw(scene, n["held-out"], seed, data_home)
    both = {"GA3C-CADRL": SACADRLPolicy(ga3c), **grid.policies}
    work = [("05 second draw", name, both[name], scene, second)
            for name in second_draw_robots(grid.policies)] + work
    # Last first: notebook 04 takes them first to last, evaluating itself any this job
    # has not reached, so the two meet once and neither waits for the other before.
    for group, name, policy, where, episodes in reversed(work):
        records(group, name, policy, where, episodes, smoke, n_jobs, seed)
        if group == "05 authors" and name == "GA3C-CADRL":  # notebook 05 forecasts first
            cnn = pinned.pinned_behavior_cnn("time split")
            tabled = {"held-out": held_out_steps([held_out, second], scene),
                      "authors' 975": steps_for(authors, scene, DEFAULT_STEP_CAP)}
            for set_name, steps in tabled.items():
                forecasts(f"BehaviorCNN {set_name}", cnn, scene, steps, smoke)


def run_reusing(policies: dict, scene, episodes, saved: dict | None = None, n_jobs: int = 1,
                seed: int = 0, step_cap: int = DEFAULT_STEP_CAP, kept: dict | None = None,
                smoke: bool = False) -> dict:
    """:func:`evaluate` for each policy, except those with valid saved records.

    Parameters
    ----------
    policies : dict of str to Policy
    saved : dict of str to path, optional
        For some policy names, a CSV of their records on these episodes
        (:func:`saved_records`); the evaluation runs only where it is
        missing or of other episodes.
    kept : dict of str to str, optional
        For some policy names, the group under which :func:`records`
        keeps their records in the model cache (``crowdnav reproduce`` evaluates
        the deep-RL robots there in the background); the others are evaluated.
    smoke : bool
        Which scale's kept records (with ``kept``).

    Returns
    -------
    dict of str to pandas.DataFrame
        The records of every policy, in the order given.
    """
    check_arguments(n_jobs=n_jobs, step_cap=step_cap, seed=seed)
    saved = saved or {}
    out = {}
    for name, policy in policies.items():
        got = None
        if name in saved:
            expected = provenance.of(policy, scene, episodes, seed, step_cap)
            got = saved_records(saved[name], episodes, expected, what=name)
        if got is None and name in (kept or {}):
            got = records(kept[name], name, policy, scene, episodes, smoke, n_jobs, seed,
                          step_cap)
        if got is None:
            got = evaluate(policy, scene, episodes, n_jobs=n_jobs, step_cap=step_cap, seed=seed)
        out[name] = got
    return out
