"""The learned models a run uses: the pinned ones of ``models/``, or retrained ones.

``crowdnav train`` trains Behavior-CNN and Grid-SA-CADRL to their stopping
rules and commits them to ``models/`` with a MANIFEST
(:mod:`crowdnav.training.manifest`).  A run of the notebooks loads those by
default, each checked against its sha256 first.  With ``retrain`` it trains
them again at the run's own budget (notebook 03's four epochs; 1000 and
4000 PPO episodes, one seed) into the model cache, never over ``models/``,
and says so in every label.
"""

from __future__ import annotations

from concurrent.futures import Future
from dataclasses import dataclass, field

import pandas as pd
from joblib.externals.loky import ProcessPoolExecutor

from crowdnav import cache
from crowdnav.data import get_data_home
from crowdnav.episodes import EpisodeSet
from crowdnav.models import cnn_path, grid_policy_path
from crowdnav.splits import time_split
from crowdnav.training import manifest

__all__ = ["GRID_SACADRL_BUDGETS", "ROBOT_NAMES", "CNNTraining", "GridModels", "behavior_cnns",
           "design_words", "grid_sacadrl", "is_pinned", "pinned_behavior_cnn", "pinned_robots",
           "residual_designs", "residual_robots", "residual_seeds", "retrained_grid_sacadrl",
           "robot_seeds", "start_behavior_cnns", "stopping_rule"]


def pinned_behavior_cnn(protocol: str = "time split", models_dir=None):
    """The pinned Behavior-CNN of a protocol, its sha256 checked."""
    from crowdnav.predictors.behavior_cnn import BehaviorCNN  # torch: seconds to import

    name = "behavior_cnn_" + protocol.replace(" ", "_")
    log = manifest.verify_all(models_dir, [name])[name]  # weights, log, and their agreement
    model = BehaviorCNN.load(manifest.verify_file(name, models_dir))
    model.metadata["training"] = training_label(manifest.read_manifest(models_dir)[name], log)
    return model


def training_label(item: dict, log=None) -> str:
    """How a pinned model was trained, in a few words (for tables and figures): where
    it stopped as its training log shows it (:func:`crowdnav.training.manifest.log_stop`,
    checked against the MANIFEST by :func:`~crowdnav.training.manifest.verify_all`)."""
    stopped = item["stopped"]
    shown = {**stopped, **(manifest.log_stop(item, log) if log is not None else {})}
    where = (f"epoch {shown['best_epoch']} of {shown['epoch']}" if "epoch" in stopped
             else f"{shown['episodes']} episodes")
    state = "converged" if stopped["converged"] else f"not converged ({stopped['reason']})"
    return f"{state}, {where}"


def behavior_cnns(windows: dict, params: dict, seed: int = 0, smoke: bool = False,
                  digest: str = "", n_jobs: int = 1, retrain: bool = False):
    """Notebook 03's Behavior-CNN per protocol: pinned, or (``retrain``) trained
    again at ``params``' budget in the background
    (:func:`start_behavior_cnns`).  Either way the result comes from ``.result()``."""
    if retrain:
        return start_behavior_cnns(windows, params, seed, smoke, digest, n_jobs)
    return _Loaded({name: pinned_behavior_cnn(name) for name in windows})


class _Loaded:
    """Pinned models, with the ``result()`` of a training in the background."""

    def __init__(self, models: dict):
        self._models = models

    def result(self) -> dict:
        return dict(self._models)


class CNNTraining:
    """Behavior-CNNs training in worker processes (:func:`start_behavior_cnns`);
    :meth:`result` waits for them, saves them and returns every protocol's."""

    def __init__(self, order, loaded: dict, futures: dict, executor, smoke: bool):
        self._order, self._models, self._futures = list(order), dict(loaded), futures
        self._executor, self._smoke = executor, smoke

    def result(self) -> dict:
        for name, future in self._futures.items():
            model = future.result()
            model.save(cnn_path(name, self._smoke))
            self._models[name] = model
        self._futures = {}
        if self._executor is not None:
            self._executor.shutdown()
            self._executor = None
        return {name: self._models[name] for name in self._order}


def start_behavior_cnns(windows: dict, params: dict, seed: int = 0, smoke: bool = False,
                        digest: str = "", n_jobs: int = 1) -> CNNTraining:
    """Notebook 03's Behavior-CNN for each protocol, from the model cache when it is there.

    A network trained before on the same number of windows of the same
    annotations with the same parameters is loaded; the others are trained
    (:meth:`~crowdnav.predictors.BehaviorCNN.fit_windows`, one thread each)
    in ``n_jobs`` worker processes and left to run: the caller goes on
    (notebook 03 fits its forests meanwhile) and collects the networks with
    :meth:`CNNTraining.result`, which saves them.  With ``n_jobs`` 1 they are
    trained here, before it returns.

    Parameters
    ----------
    windows : dict
        ``{protocol: {"train": Windows, "val": Windows, ...}}``.
    params : dict
        :class:`~crowdnav.predictors.BehaviorCNN` parameters (``seed`` apart).
    seed, smoke, digest, n_jobs
        ``digest``: the annotations' (``Trajectories.digest``).
    """
    from crowdnav.predictors.behavior_cnn import BehaviorCNN  # torch: seconds to import

    loaded, todo = {}, []
    for name, parts in windows.items():
        wanted = {"n_windows": len(parts["train"]), "annotation_digest": digest,
                  "params": BehaviorCNN(seed=seed, **params).model_params()}
        # Stale metadata retrains quietly; an unreadable file with one warning naming it.
        model = cache.cached(cnn_path(name, smoke),
                             lambda p, w=wanted: BehaviorCNN.load(p, expect=w), lambda: None)
        if model is None:
            todo.append(name)
        else:
            loaded[name] = model
    args = {name: (params, seed, windows[name]["train"], windows[name]["val"], digest)
            for name in todo}
    jobs = min(int(n_jobs), len(todo))
    if jobs <= 1:
        fitted = {name: Future() for name in args}
        for name, a in args.items():
            fitted[name].set_result(_fit_cnn(*a))
        return CNNTraining(windows, loaded, fitted, None, smoke)
    # A pool of its own, not joblib's reusable one, which a later joblib call
    # could resize under the running trainings.
    executor = ProcessPoolExecutor(max_workers=jobs)
    futures = {name: executor.submit(_fit_cnn, *a) for name, a in args.items()}
    return CNNTraining(windows, loaded, futures, executor, smoke)


def _fit_cnn(params, seed, train, val, digest):
    from crowdnav.predictors.behavior_cnn import BehaviorCNN  # torch: seconds to import

    return BehaviorCNN(seed=seed, **params).fit_windows(train, val, digest=digest)


@dataclass
class GridModels:
    """The Grid-SA-CADRL policies of a run.

    Attributes
    ----------
    policies : dict
        Label -> policy: per seed, the policy trained to its stopping rule and
        the paper-budget snapshot (pinned), or the two budgets of a retrained run.
    slugs : dict
        Label -> a short file-name-safe name (for the records' CSV).
    groups : dict
        Group label -> the labels of its seeds (``converged`` and the
        paper's budget).
    logs : dict
        Seed -> its training log (one row per validation).
    stopped : dict
        Seed -> where and why its training stopped.
    paper_budget : int
    training : str
        ``"pinned"`` or ``"retrained"``.
    """

    policies: dict
    slugs: dict
    groups: dict
    logs: dict
    stopped: dict = field(default_factory=dict)
    paper_budget: int = 1000
    training: str = "pinned"


ROBOT_NAMES = {"grid-sacadrl": "Grid-SA-CADRL", "ego-grid": "Ego-grid PPO (not in the paper)"}
"""How tables name each pinned RL robot."""


def is_pinned(kind: str, models_dir=None) -> bool:
    """Whether the MANIFEST lists any seed of the RL robot ``kind``."""
    return any(item.get("kind") == kind for item in manifest.read_manifest(models_dir).values())


ROBOT_RUNS = ("rule", "")
"""The runs of a pinned RL robot, by preference: ``<robot>_rule_seed<k>``,
trained under the field's PPO settings to the paired stopping rule with a cap of
millions of steps (:mod:`crowdnav.training.screen`), else ``<robot>_seed<k>``,
trained by ``crowdnav train`` beside its snapshot at the paper's budget."""


def robot_seeds(kind: str, models_dir=None) -> dict:
    """``{seed: MANIFEST name}`` of the pinned RL robot ``kind``: the seeds of the
    first run of :data:`ROBOT_RUNS` that has every seed any of them has.

    A run replaces another only once it has all its seeds, so that the seeds a
    table groups were trained alike (a snapshot at the paper's budget is no run
    of its own)."""
    prefix = kind.replace("-", "_")
    runs = {run: {} for run in ROBOT_RUNS}
    for name, item in manifest.read_manifest(models_dir).items():
        if item.get("kind") != kind:
            continue
        seed = int(item["seed"])
        for run in ROBOT_RUNS:
            if name == "_".join(filter(None, (prefix, run, f"seed{seed}"))):
                runs[run][seed] = name
    every = set().union(*runs.values())
    chosen = next((found for found in runs.values() if found and set(found) == every), {})
    return dict(sorted(chosen.items()))


def stopping_rule(item: dict) -> str:
    """Which rule a pinned RL run was trained under, in words, read from its MANIFEST settings.

    ``docs/training.md`` describes both rules: the paired rule (section "The
    stopping rule: paired, on caused collisions and delay"; settings
    ``stopping``, the best checkpoint kept) and the earlier unpaired one the
    first RL robots were pinned with (section "The earlier rule: unpaired, the
    last checkpoint"; settings ``min_episodes`` and no ``stopping``).  A run
    whose first permitted check lies beyond its own caps is a screening run,
    stopped by a cap, not by a rule.
    """
    settings = item.get("settings", {})
    cap = settings.get("max_steps")
    if "stopping" in settings:
        floor = settings["stopping"]["min_steps"]
        once = ("; its step cap equals that floor, so the rule was consulted once, at the cap"
                if cap is not None and cap <= floor else "")
        return ("the paired stopping rule (docs/training.md, \"The stopping rule\"): "
                f"never before {floor / 1e6:g} M steps, the best checkpoint kept{once}")
    if "min_episodes" not in settings:
        raise ValueError(f"models/MANIFEST: {item.get('file')} names no stopping rule")
    first = settings["min_episodes"]
    if first >= settings.get("max_episodes", float("inf")) or (cap and first > cap):
        limit = f"{cap / 1e6:g} M steps" if cap else f"{settings['max_episodes']:,} episodes"
        return f"no stopping rule (a screening run to its cap of {limit}, the last checkpoint kept)"
    return ("the earlier, unpaired rule (docs/training.md, \"The earlier rule\"): means of "
            f"{settings['n_validation']} validation episodes compared every "
            f"{settings['validate_every']:,} episodes from {first:,} episodes on, "
            "the last checkpoint kept")


def _stopped_label(display: str, stopped: dict, seed: int) -> str:
    """``"<robot>, <state> at <where>, seed <k>"``: a run capped in steps says
    its steps, one trained in episodes its episodes."""
    state = "converged" if stopped["converged"] else "NOT converged"
    steps = stopped.get("stopped at steps")
    where = f"{steps / 1e6:.2f} M steps" if steps else f"{stopped['episodes']} episodes"
    return f"{display}, {state} at {where}, seed {seed}"


def pinned_robots(kind: str = "grid-sacadrl", models_dir=None,
                  snapshots: bool = True) -> GridModels:
    """Every pinned seed of an RL robot (``kind`` as in the MANIFEST), its sha256
    checked: the run :func:`robot_seeds` prefers, trained to its stopping rule,
    and (``snapshots``) the one at the paper's budget of 1000
    episodes where that seed's ``crowdnav train`` run saved it."""
    from crowdnav.training.ppo import ROBOTS  # torch: seconds to import

    display, prefix = ROBOT_NAMES[kind], kind.replace("-", "_")
    entries = manifest.read_manifest(models_dir)
    runs = robot_seeds(kind, models_dir)
    if not runs:
        raise manifest.ModelFileError(
            f"models/MANIFEST lists no {display}: train it with `crowdnav train {kind}` "
            "or run `crowdnav reproduce --retrain`")
    load = ROBOTS[kind].code.POLICY.load
    # The paper-budget snapshot of each seed's `crowdnav train` run, if it has one.
    budgets = {seed: entries[f"{prefix}_seed{seed}"]["settings"]["paper_budget"]
               for seed in runs if f"{prefix}_seed{seed}" in entries} if snapshots else {}
    snaps = {seed: f"{prefix}_seed{seed}_{paper}" for seed, paper in budgets.items() if paper}
    # Weights and logs of their sha256, each entry as its log shows it.
    checked = manifest.verify_all(models_dir, [*runs.values(), *snaps.values()])
    policies, slugs, logs, stopped = {}, {}, {}, {}
    final_labels, budget_labels = [], []
    slug = display.split(" (")[0].replace(" ", "-")
    for seed, name in runs.items():
        # Where it stopped, from its log (verify_all checked the MANIFEST agrees).
        stopped[seed] = {**entries[name]["stopped"],
                         **manifest.log_stop(entries[name], checked[name]),
                         "trained under": stopping_rule(entries[name])}
        label = _stopped_label(display, stopped[seed], seed)
        policies[label] = load(manifest.verify_file(name, models_dir))
        run = "rule" if name != f"{prefix}_seed{seed}" else "final"
        slugs[label] = f"{slug}-{run}-seed{seed}"
        final_labels.append(label)
        logs[seed] = checked[name]
    for seed, name in snaps.items():
        paper = budgets[seed]
        snap = f"{display}, {paper} episodes (the paper's budget), seed {seed}"
        policies[snap] = load(manifest.verify_file(name, models_dir))
        slugs[snap] = f"{slug}-{paper}-seed{seed}"
        budget_labels.append(snap)
    paper = next(iter(budgets.values()), 1000)
    groups = {f"{display}, trained to its stopping rule ({_seeds(runs)})": final_labels}
    if budget_labels:
        groups[f"{display}, {paper} episodes, the paper's budget ({_seeds(snaps)})"] = \
            budget_labels
    return GridModels(policies, slugs, groups, logs, stopped, paper, "pinned")


def _seeds(found) -> str:
    return f"{len(found)} seed" + ("s" if len(found) > 1 else "")


def grid_sacadrl(scene, smoke: bool = False, seed: int = 0, data_home=None,
                 retrain: bool = False) -> GridModels:
    """Notebook 04's Grid-SA-CADRL policies: pinned, or (``retrain``) trained
    again at the run's budgets (:func:`retrained_grid_sacadrl`)."""
    if not retrain:
        return pinned_robots("grid-sacadrl")
    policies, log, _ = retrained_grid_sacadrl(scene, smoke, seed, data_home)
    first, last = GRID_SACADRL_BUDGETS[bool(smoke)]
    scale = "smoke" if smoke else "this run's"
    labels = {n: f"Grid-SA-CADRL, {n} episodes (retrained, {scale} budget), seed {seed}"
              for n in (first, last)}
    return GridModels({labels[n]: policies[n] for n in (last, first)},
                      {labels[n]: f"Grid-SA-CADRL-{n}-retrained" for n in (last, first)},
                      {f"Grid-SA-CADRL, {last} episodes, retrained (1 seed)": [labels[last]],
                       f"Grid-SA-CADRL, {first} episodes, retrained (1 seed)": [labels[first]]},
                      {seed: log}, {seed: {"episodes": last, "reason": f"{scale} budget",
                                           "converged": False}}, first, "retrained")


GRID_SACADRL_BUDGETS = {False: (1000, 4000), True: (4, 8)}
"""Training episodes of the two retrained Grid-SA-CADRL rows, full and smoke:
the paper's budget (1000) and a longer run."""


def retrained_grid_sacadrl(scene, smoke: bool = False, seed: int = 0, data_home=None,
                           progress: bool = False):
    """Grid-SA-CADRL as notebook 04 retrains it, taken from the model cache when it is there.

    Trained with :func:`crowdnav.policies.grid_cadrl.train_grid_sacadrl` on
    1000 episodes that start in the time split's training window (seed
    ``seed + 1``), scored every 250 episodes on 100 validation episodes of
    the validation window (seed ``seed + 2``), with snapshots at both
    budgets of :data:`GRID_SACADRL_BUDGETS`.  Weights saved with the same
    training metadata are loaded instead; a second process waits for a
    training in progress (``crowdnav reproduce`` starts this one early,
    beside notebooks 01-03) and then loads its weights (:func:`crowdnav.cache.cached`).

    Returns
    -------
    policies : dict of int to GridSACADRLPolicy
        By training episodes.
    log : pandas.DataFrame
        The training log (see ``train_grid_sacadrl``).
    validation : EpisodeSet
    """
    import crowdnav.policies.grid_cadrl as grid_cadrl  # torch: seconds to import

    budgets = GRID_SACADRL_BUDGETS[bool(smoke)]
    split = time_split(data_home)
    training = EpisodeSet.generate(scene, 1000, seed=seed + 1, window=split.window("train"))
    validation = EpisodeSet.generate(scene, 12 if smoke else 100, seed=seed + 2,
                                     window=split.window("val"))
    weights = grid_policy_path(smoke)
    # Smoke: short rollouts, so that PPO updates within its few episodes.
    settings = grid_cadrl.PPOSettings(n_steps=32 if smoke else 256)
    # The settings are part of the key: weights trained on another schedule or
    # reward are retrained, not reused.
    wanted = {"seed": seed, "episodes_seed": seed + 1, "validation_seed": seed + 2,
              "format": grid_cadrl.MODEL_FORMAT, "algorithm": "PPO (stable-baselines3)",
              **settings.metadata()}

    def saved(log_path):
        # A corrupt snapshot (a save cut short by an older version) is retrained
        # with one warning naming it, never fatal on every later run.
        policies = {n: cache.load_or_rebuild(
            grid_cadrl.snapshot_path(weights, n),
            lambda p, n=n: grid_cadrl.GridSACADRLPolicy.load(p, expect={**wanted,
                                                                        "n_episodes": n}),
            lambda: None, (FileNotFoundError, ValueError)) for n in budgets}
        if None in policies.values():
            raise ValueError("a snapshot is missing or stale")
        text = log_path.read_text()
        if manifest.text_digest(text) != policies[budgets[1]].metadata.get("log_sha256"):
            raise cache.CorruptEntry("the log does not match the digest its weights carry")
        return policies, pd.read_csv(log_path)

    def train():
        policies, log = grid_cadrl.train_grid_sacadrl(
            scene, training, get_data_home(data_home) / "cadrl_ros" / "network_01900000",
            settings=settings, n_episodes=budgets[1], validation=validation, snapshots=[budgets[0]],
            validate_every=2 if smoke else 250, seed=seed, progress=progress)
        text = log.to_csv(index=False)
        for n, policy in policies.items():
            # The log's digest inside the weights: a log altered later is caught.
            policy.metadata = {**policy.metadata, "log_sha256": manifest.text_digest(text)}
            policy.save(grid_cadrl.snapshot_path(weights, n))
        policies[budgets[1]].save(weights)  # the one notebook 05 loads
        # The log last: its presence says the weights beside it are complete.
        cache.write_text(weights.with_suffix(".csv"), text)
        return policies, log

    return (*cache.cached(weights.with_suffix(".csv"), saved, train), validation)


RESIDUAL_KIND = "residual-rf"
RESIDUAL_NAME = "Residual PPO over D* Lite + RandomForest (not in the paper)"
RESIDUAL_RUNS = ("rule", "screen")
"""The residual robot's runs of the default reward and no warm start, by preference:
trained to the paired stopping rule (``screen --rule``), else the screening run."""


def residual_seeds(models_dir=None) -> dict:
    """``{seed: MANIFEST name}`` of the pinned residual robot over D* Lite +
    RandomForest (:data:`RESIDUAL_RUNS`; the frontier's other collision weights
    and warm starts are other designs)."""
    found = {}
    for name, item in manifest.read_manifest(models_dir).items():
        label = item.get("settings", {}).get("label")
        if item.get("kind") != RESIDUAL_KIND or label not in RESIDUAL_RUNS:
            continue
        seed = int(item["seed"])
        rank = RESIDUAL_RUNS.index(label)
        if seed not in found or rank < found[seed][0]:
            found[seed] = (rank, name)
    return {seed: found[seed][1] for seed in sorted(found)}


RUN_WORDS = {"rule": "trained under the paired stopping rule",
             "screen": "a screening run to its step cap"}
"""How a table or sentence names each run label of :data:`RESIDUAL_RUNS`."""


def design_words(label: str) -> str:
    """A residual run's label (:func:`residual_designs`' keys) in words:
    ``"screen_caused1"`` -> ``"a screening run to its step cap, a caused collision
    weighted -1"``."""
    run, _, weight = label.partition("_caused")
    words = RUN_WORDS.get(run, run)
    return f"{words}, a caused collision weighted -{weight}" if weight else words


def residual_designs(models_dir=None) -> dict:
    """``{run label: [seeds]}`` of every pinned residual robot over D* Lite +
    RandomForest: the default reward's runs and the frontier's other collision
    weights (``screen_caused1``: the weight -1), for the record of which exist."""
    found = {}
    for item in manifest.read_manifest(models_dir).values():
        if item.get("kind") == RESIDUAL_KIND:
            found.setdefault(item.get("settings", {}).get("label", ""), []).append(
                int(item["seed"]))
    return {label: sorted(seeds) for label, seeds in sorted(found.items())}


def residual_robots(predictor, models_dir=None) -> GridModels:
    """Every pinned seed of the residual robot (:func:`residual_seeds`), its sha256
    and log checked, seeing ``predictor`` (D* Lite's and the network's forecasts:
    the fitted forest, or a table of its forecasts).

    ``stopped`` gives, per seed, where its training stopped (steps and
    episodes), why, the steps of the checkpoint kept (the best on the dense
    validation set) and the processor time."""
    from crowdnav.policies.forecast_grid import ResidualPolicy, load_policy  # torch

    names = residual_seeds(models_dir)
    if not names:
        raise manifest.ModelFileError(
            "models/MANIFEST lists no residual robot: train it with `python -m "
            "crowdnav.training.screen residual-rf --rule --out models/`")
    entries = manifest.read_manifest(models_dir)
    checked = manifest.verify_all(models_dir, list(names.values()))
    policies, slugs, logs, stopped = {}, {}, {}, {}
    for seed, name in names.items():
        item, log = entries[name], checked[name]
        where = item["stopped"]
        steps = int(where.get("stopped at steps", log["timesteps"].iloc[-1]))
        state = "converged" if where["converged"] else "NOT converged"
        kept = int(where.get("best at steps", steps))
        # Where training stopped and which checkpoint is kept (the best, not the last).
        label = (f"{RESIDUAL_NAME}, {state}: stopped at {steps / 1e6:.2f} M steps, kept its "
                 f"{kept / 1e6:.2f} M checkpoint, seed {seed}")
        policies[label] = load_policy(manifest.verify_file(name, models_dir), predictor,
                                      expect=ResidualPolicy)
        slugs[label] = f"Residual-RF-seed{seed}"
        logs[seed] = log
        shown = manifest.log_stop(item, log)  # checked against the MANIFEST above
        stopped[seed] = {"model": name,
                         "episodes": shown.get("stopped at episodes", shown["episodes"]),
                         "steps": steps,
                         "reason": where["reason"], "converged": where["converged"],
                         "kept at steps": kept,
                         # Screened before the paired rule: no rule, the last checkpoint kept.
                         "stopping rule's last verdict": where.get(
                             "rule", "none: a screening run, stopped at its step cap"),
                         "trained under": stopping_rule(item),
                         "processor minutes": round(item["processor_seconds"] / 60, 1)}
    return GridModels(policies, slugs, {f"{RESIDUAL_NAME} ({_seeds(names)})": list(policies)}, logs,
                      stopped, None, "pinned")
