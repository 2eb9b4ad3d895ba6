"""``crowdnav train grid-sacadrl | ego-grid``: an RL robot trained by PPO to a stopping rule.

Each seed is an independent job.  Training runs in *segments* of
``validate_every`` episodes; after each one the greedy policy is scored on a
fixed validation set at test-like density (:mod:`crowdnav.training.validation`,
the same for every seed), and the state -- the weights, the optimiser, the
log, the stopping rule's memory -- is saved in the model cache.  Every
segment starts from a seed derived from ``(seed, segment)``, with the
environments reset, so a run that was interrupted and resumed ends with the
same weights as one that never was.

The stopping rule (:mod:`crowdnav.training.stopping`): a paired, per-episode
comparison of the current checkpoint with the best one a quarter of training
ago, on caused collisions and on delay; from 2 M environment steps on, stop
when the 95% upper bounds of further improvement are below 3%.  The best
checkpoint is the one kept.  The caps (``max_episodes``, ``max_hours`` of
processor time) stop a run that never settles; it is then reported as not
converged, with the rule's last verdict (still falling, or not shown flat).
"""

from __future__ import annotations

import dataclasses
import math
import shutil
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import joblib
import numpy as np
import pandas as pd
import torch
from tqdm.auto import tqdm

from crowdnav import cache, data, parallel
from crowdnav.evaluate import bootstrap, evaluate, summarise
from crowdnav.policies import sb3
from crowdnav.policies.grid_cadrl import PPOSettings
from crowdnav.sim import EpisodeSet, Simulator, load_scene
from crowdnav.splits import time_split
from crowdnav.training import manifest
from crowdnav.training.stopping import PairedStop, Tracker
from crowdnav.training.validation import DenseValidation, dense_validation

__all__ = ["ALL_ROBOTS", "FORECAST_ROBOTS", "ROBOTS", "PPOTraining", "check_numbers",
           "default_config", "train_seed", "train_seeds", "training_pool",
           "validation_episodes"]


@dataclass(frozen=True)
class Robot:
    """An RL robot the trainer knows: a policy module with ``make_ppo``,
    ``greedy_from_sb3``, ``policy_from_state``, ``model_metadata`` and ``POLICY``.

    A robot that sees a predictor's forecasts names its ``kind``
    (:data:`crowdnav.policies.forecast_grid.POLICIES`) and its ``forecast``
    (:data:`crowdnav.training.forecasts.FORECASTS`); :meth:`trainee` binds the
    interface to that predictor's training and test forecasts.
    """

    name: str
    module: str
    kind: str | None = None
    forecast: str | None = None

    @property
    def code(self):
        import importlib  # the robot's module by name, imported when it is trained

        return importlib.import_module(self.module)

    def trainee(self, scene, pool, dense_scene, dense, check, step_cap: int, data_home=None):
        """The trainer's interface: the module itself, or for a forecast robot its
        :func:`~crowdnav.training.forecast_robots.trainee`, bound to out-of-fold
        forecasts of the pool's steps in training, to the test-time predictor's of
        the dense validation episodes on ``dense_scene`` in its greedy policies, and
        to that predictor's of the ``check`` episodes on ``scene`` in the policies
        it saves (:func:`check_numbers`)."""
        if self.forecast is None:
            return self.code
        return self.code.trainee(self, scene, pool, dense_scene, dense, check, step_cap,
                                 data_home)


ROBOTS = {
    "grid-sacadrl": Robot("grid-sacadrl", "crowdnav.policies.grid_cadrl"),
    "ego-grid": Robot("ego-grid", "crowdnav.policies.ego_grid"),
}
"""The RL robots ``crowdnav train`` knows: the paper's Grid-SA-CADRL (from the
cadrl_ros checkpoint) and the ego-grid robot (not in the paper)."""

FORECAST_ROBOTS = {
    name: Robot(name, "crowdnav.training.forecast_robots", kind, forecast)
    for name, kind, forecast in (
        ("ego-forecast-cv", "ego-forecast", "ConstantVelocity"),
        ("ego-forecast-rf", "ego-forecast", "RandomForest"),
        ("residual-cv", "residual", "ConstantVelocity"),
        ("residual-rf", "residual", "RandomForest"),
    )
}
"""The robots that see what D* Lite + a predictor sees (:mod:`crowdnav.policies.forecast_grid`),
trained by :func:`train_seed` beside those of :data:`ROBOTS`; not yet pinned."""

ALL_ROBOTS = {**ROBOTS, **FORECAST_ROBOTS}


@dataclass(frozen=True)
class PPOTraining:
    """Everything that decides one seed's RL training (also its cache key, :meth:`key`)."""

    seed: int = 0
    """PPO's seed (sampling, mini-batches, which training episode each environment
    draws).  The network starts from the same weights whatever the seed."""
    robot: str = "grid-sacadrl"
    """One of :data:`ROBOTS`."""
    ppo: PPOSettings = field(default_factory=PPOSettings)
    """The schedule and reward (:class:`~crowdnav.policies.grid_cadrl.PPOSettings`)."""
    n_pool: int = 4000
    pool_seed: int = 1
    """The training episodes the environments draw from: generated in the time
    split's training window, the same for every seed."""
    n_validation: int = 300
    validation_seed: int = 2
    """The episodes of the MANIFEST's check, in the validation window."""
    validate_every: int = 1000
    """Training episodes between two validations."""
    dense: DenseValidation = field(default_factory=DenseValidation)
    """The validation set the stopping rule sees (:mod:`crowdnav.training.validation`)."""
    stopping: PairedStop = field(default_factory=PairedStop)
    """The stopping rule (:mod:`crowdnav.training.stopping`); its ``exchange``
    is read off the reward's weights at training."""
    max_episodes: int = 60000
    max_hours: float = 2.0
    """The caps (processor time): a run stopped by one is reported as not converged."""
    paper_budget: int | None = 1000
    """The paper's 1000 training episodes: that snapshot is kept too (None: not kept)."""
    max_steps: int | None = None
    """A cap of environment steps (None: none); a run stopped by it is not converged."""
    label: str = ""
    """Appended to the model's name: designs of one robot kept apart."""
    warm_start: str | None = None
    """``"bc"``: behaviour cloning of D* Lite on the robot's own training forecasts
    before PPO (:mod:`crowdnav.training.imitation`; forecast robots only)."""

    _SINCE = ("max_steps", "label", "warm_start")
    """Fields added after robots were pinned: in :meth:`key` only when they
    differ from their defaults, so older runs keep their keys."""

    def __post_init__(self):
        if self.robot not in ALL_ROBOTS:
            raise ValueError(f"robot must be one of {sorted(ALL_ROBOTS)}, got {self.robot!r}")
        # ``not x > 0`` also refuses nan, which every comparison lets through.
        if not 0 < self.max_hours < math.inf or self.max_episodes < 1:
            raise ValueError("max_hours must be finite and above 0, and max_episodes at least 1, "
                             f"got {self.max_hours} and {self.max_episodes}")
        if self.warm_start not in (None, "bc"):
            raise ValueError(f"warm_start must be None or 'bc', got {self.warm_start!r}")
        if self.warm_start and self.robot not in FORECAST_ROBOTS:
            raise ValueError("a warm start needs a robot that sees forecasts")
        if self.validate_every < 1 or (self.paper_budget is not None
                                       and self.paper_budget % self.validate_every):
            raise ValueError("validate_every must be positive and divide paper_budget")
        if self.dense.step_cap != self.ppo.step_cap:
            raise ValueError(f"the dense validation's step cap {self.dense.step_cap} is not "
                             f"the training's {self.ppo.step_cap}")

    @property
    def name(self) -> str:
        label = f"_{self.label}" if self.label else ""
        return f"{self.robot.replace('-', '_')}{label}_seed{self.seed}"

    def key(self) -> dict:
        """The settings that decide the weights (the caps apart)."""
        out = dataclasses.asdict(self)
        for cap in ("max_episodes", "max_hours", "max_steps", "label"):
            out.pop(cap)
        for name in ("warm_start",):
            if out[name] is None:
                out.pop(name)
        for name in PPOSettings._SINCE:
            if out["ppo"][name] == getattr(PPOSettings, name):
                out["ppo"].pop(name)
        return out


def training_pool(scene, config: PPOTraining, data_home=None) -> EpisodeSet:
    """The episodes the environments draw from, in the time split's training window."""
    window = time_split(data_home).window("train")
    return EpisodeSet.generate(scene, config.n_pool, seed=config.pool_seed, window=window)


def validation_episodes(scene, config: PPOTraining, data_home=None,
                        n: int | None = None) -> EpisodeSet:
    """The fixed validation episodes (the first ``n`` of them), in the validation window.

    The generator draws one episode after another from one stream, so the
    first ``n`` are the same whatever the set's size."""
    window = time_split(data_home).window("val")
    return EpisodeSet.generate(scene, config.n_validation if n is None else n,
                               seed=config.validation_seed, window=window)


def _validation_row(policy, scene, validation, step_cap: int) -> tuple[dict, pd.DataFrame]:
    records = evaluate(policy, scene, validation, n_jobs=1, step_cap=step_cap)
    s = summarise(records)
    interval = bootstrap(records, n_resamples=1000, seed=0)
    row = {k: s[k] for k in ("delay (%)", "success rate", "timeouts", "SR", "SP", "MRP",
                             "held", "swaps")}
    for stat, name in (("MRP", "MRP half-width"), ("delay (%)", "delay half-width")):
        row[name] = float(interval.loc[stat, "high"] - interval.loc[stat, "low"]) / 2
    return row, records


CHECK_EPISODES = 4
"""Validation episodes whose results (and first observations' logits) the MANIFEST records."""


def check_numbers(policy, scene, validation, step_cap: int) -> dict:
    """Outputs of ``policy`` on a small fixed sample, for the MANIFEST's check."""
    sample = validation.head(CHECK_EPISODES)
    records = evaluate(policy, scene, sample, n_jobs=1, step_cap=step_cap)
    logits = []
    for i in range(len(sample)):
        episode = sample[i]
        walkable = sample.walkable_for(scene)
        policy.reset(scene, episode, walkable)
        obs = policy.observe(Simulator(scene, episode, walkable, step_cap).state())
        logits.append([round(float(v), 6) for v in policy.logits(obs)])
    return {"episodes": CHECK_EPISODES, "steps": records["steps"].astype(int).tolist(),
            "caused": (records["SP"] + records["MRP"] + records["swaps"]).astype(int).tolist(),
            "first_logits": logits, "logits_atol": 1e-4}


def _segment_seed(seed: int, segment: int) -> int:
    return int(np.random.SeedSequence([int(seed), int(segment)]).generate_state(1)[0])


def train_seed(config: PPOTraining, data_home=None, out_dir=None,
               progress: bool = True, position: int = 0, force: bool = False,
               command: str | None = None) -> dict:
    """Train (or resume) one seed to the stopping rule; write it to ``out_dir``
    (default :func:`~crowdnav.training.manifest.trained_dir`, in the model cache).

    The weights, log and MANIFEST entries go in as one step
    (:func:`~crowdnav.training.manifest.install`); a converged model there is
    replaced by one that is not only with ``force``.  ``command`` is the
    command the entries record (default the ``crowdnav train`` one).

    Returns
    -------
    dict
        ``{name: MANIFEST entry}`` for the converged weights and the
        paper-budget snapshot.
    """
    # Heavy and optional: only training needs stable-baselines3.
    from stable_baselines3.common.callbacks import BaseCallback

    out_dir = Path(out_dir or manifest.trained_dir())
    scene = load_scene(data_home)
    commit = manifest.current_commit()  # the code that trains, not the code at the end
    pool = training_pool(scene, config, data_home)
    validation = validation_episodes(scene, config, data_home)
    dense_scene, dense, _ = dense_validation(scene, config.dense, data_home)
    tracker = Tracker(dataclasses.replace(config.stopping,
                                          exchange=PairedStop.for_reward(
                                              dict(config.ppo.reward)).exchange))
    # A forecast robot's greedy policies see the test-time predictor's forecasts
    # of the crowd they are validated in: the dense scene's.
    robot = ALL_ROBOTS[config.robot].trainee(scene, pool, dense_scene, dense,
                                             validation.head(CHECK_EPISODES),
                                             config.ppo.step_cap, data_home)
    digest = scene.trajectories.digest
    key = {**config.key(), "data": digest}
    checkpoint = (data.models_dir() / "checkpoints"
                  / f"{config.name}-{manifest.text_digest(repr(key))[:16]}.pt")
    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # one core per seed: deterministic, and seeds run side by side
    step_cap = config.ppo.step_cap
    prefix = data.get_data_home(data_home) / "cadrl_ros" / "network_01900000"
    model = robot.make_ppo(scene, pool, prefix, config.ppo, config.seed)
    saved = cache.load_checkpoint(checkpoint, {"key": key})
    state = {"episodes": 0, "segment": 0, "rows": [], "cpu_seconds": 0.0,
             "wall_seconds": 0.0, "snapshot": None, "stopped": None, "resumed": 0,
             "warm_start": None, "rule": tracker.state()}
    if saved is not None:
        model.policy.load_state_dict(saved["policy"])
        model.policy.optimizer.load_state_dict(saved["optimizer"])
        model.num_timesteps = saved["timesteps"]
        state = {k: saved.get(k, v) for k, v in state.items()}
        tracker.restore(state["rule"])
        state["resumed"] += 1
        if state["stopped"] != "converged":
            state["stopped"] = None
    cpu0 = time.process_time() - state["cpu_seconds"]
    wall0 = time.perf_counter() - state["wall_seconds"]

    def greedy():
        return robot.greedy_from_sb3(model)

    def validate(row):
        policy = greedy()
        scores, records = _validation_row(policy, dense_scene, dense, step_cap)
        row = {**row, **scores}
        decision = tracker.update(records, model.num_timesteps, policy.network.state_dict(),
                                  row)
        state["rows"].append({**row, **decision.row()})
        return decision

    def save():
        state["cpu_seconds"] = time.process_time() - cpu0
        state["wall_seconds"] = time.perf_counter() - wall0
        state["rule"] = tracker.state()
        cache.save_checkpoint({"key": key, **state, "timesteps": model.num_timesteps,
                          "policy": model.policy.state_dict(),
                          "optimizer": model.policy.optimizer.state_dict()}, checkpoint)

    class Segment(BaseCallback):
        def __init__(self, target):
            super().__init__()
            self.target, self.caused, self.suffered, self.finished = target, 0, 0, 0

        def _on_step(self) -> bool:
            caused, suffered, finished = sb3.tally(self.locals["infos"], self.locals["dones"])
            self.caused, self.suffered = self.caused + caused, self.suffered + suffered
            self.finished += finished
            state["episodes"] += finished
            bar.update(finished)
            if config.max_steps is not None and self.model.num_timesteps >= config.max_steps:
                return False
            return state["episodes"] < self.target

    bar = tqdm(total=config.max_episodes, initial=state["episodes"], position=position,
               desc=f"{config.robot} seed {config.seed}", disable=not progress)
    try:
        if not state["rows"] and config.warm_start == "bc":
            # What each stage gives on validation: the untrained prior, then the clone.
            prior, _ = _validation_row(greedy(), dense_scene, dense, step_cap)
            cloning, log = robot.imitate(scene, pool, config.ppo, model, config.seed)
            state["warm_start"] = {"method": "behaviour cloning of D* Lite on the training "
                                   "forecasts", "settings": cloning,
                                   "log": log, "prior validation": prior,
                                   "processor seconds": time.process_time() - cpu0}
        if not state["rows"]:
            validate({"episodes": 0, "timesteps": 0, "seconds": 0.0, "processor seconds": 0.0})
            save()
        while state["stopped"] is None:
            if state["episodes"] >= config.max_episodes:
                state["stopped"] = "max episodes"
                break
            if time.process_time() - cpu0 >= config.max_hours * 3600:
                state["stopped"] = "time cap"
                break
            if config.max_steps is not None and model.num_timesteps >= config.max_steps:
                state["stopped"] = "step cap"
                break
            # Each segment from its own seed, environments reset: a resumed run
            # continues exactly as an uninterrupted one.
            model.set_random_seed(_segment_seed(config.seed, state["segment"]))
            model._last_obs = None
            segment = Segment(state["episodes"] + config.validate_every)
            model.learn(total_timesteps=10**9, callback=segment, reset_num_timesteps=False)
            state["segment"] += 1
            n = max(segment.finished, 1)
            decision = validate({"episodes": state["episodes"], "timesteps": model.num_timesteps,
                                 "seconds": time.perf_counter() - wall0,
                                 "processor seconds": time.process_time() - cpu0,
                                 "caused per episode": segment.caused / n,
                                 "suffered per episode": segment.suffered / n})
            row = state["rows"][-1]
            if (state["snapshot"] is None and config.paper_budget is not None
                    and state["episodes"] >= config.paper_budget):
                state["snapshot"] = {"episodes": state["episodes"],
                                     "network": greedy().network.state_dict()}
            if decision.stop:
                state["stopped"] = "converged"
            bar.set_postfix(MRP=row["MRP"], delay=f"{row['delay (%)']:.1f}")
            save()
    finally:
        bar.close()
        torch.set_num_threads(threads)
    save()

    log = pd.DataFrame(state["rows"])
    # Written beside each other in a scratch folder, then installed with their
    # MANIFEST entries as one step (manifest.install).
    scratch = Path(tempfile.mkdtemp(prefix="crowdnav-train-"))
    try:
        return _write_models(config, robot, state, tracker, log, scene, validation, digest,
                             commit, cache.checkpoint_commits(checkpoint), scratch, out_dir,
                             force, command)
    finally:
        shutil.rmtree(scratch, ignore_errors=True)


def _write_models(config, robot, state, tracker, log, scene, validation, digest, commit,
                  commits, scratch: Path, out_dir: Path, force: bool,
                  command: str | None = None) -> dict:
    """The final weights and the paper-budget snapshot, their log and their MANIFEST
    entries, written into ``scratch`` and installed into ``out_dir``."""
    step_cap = config.ppo.step_cap
    log_file = scratch / f"{config.name}.csv"
    cache.write_text(log_file, log.to_csv(index=False))
    base = {**robot.model_metadata(), "algorithm": "PPO (stable-baselines3)",
            "seed": config.seed, "settings": {**config.key(), "ppo": config.ppo.metadata()},
            "episodes_seed": config.pool_seed, "validation_seed": config.validation_seed}
    # The best checkpoint is the one kept, not the last.
    final = robot.policy_from_state(tracker.best_weights)
    best, last = tracker.best_row, state["rows"][-1]
    snapshot = (None if state["snapshot"] is None
                else robot.policy_from_state(state["snapshot"]["network"]))
    items = {}
    settings = {**dataclasses.asdict(config), "ppo": config.ppo.metadata()}
    for name, policy, episodes, stopped in (
            (config.name, final, best["episodes"], state["stopped"]),
            (f"{config.name}_{config.paper_budget}", snapshot,
             None if snapshot is None else state["snapshot"]["episodes"], "the paper's budget")):
        if policy is None:
            continue
        policy.metadata = {**base, "n_episodes": episodes, "stopped": stopped}
        path = policy.save(scratch / f"{name}.pt")
        row = best if name == config.name else \
            log[log["episodes"] == episodes].iloc[-1].to_dict()
        where = {"episodes": int(episodes), "reason": stopped, "converged": stopped == "converged"}
        if name == config.name:
            where.update({"stopped at episodes": int(last["episodes"]),
                          "stopped at steps": int(last["timesteps"]),
                          "best at steps": int(best["timesteps"]), "rule": last["rule"]})
        items[name] = manifest.entry(
            path, command=command or f"crowdnav train {config.robot} --seeds {config.seed}",
            seed=config.seed, data_digest=digest, settings=settings,
            wall_seconds=(last if name == config.name else row)["seconds"],
            processor_seconds=(last if name == config.name else row)["processor seconds"],
            stopped=where,
            validation={k: row[k] for k in ("delay (%)", "MRP", "SP", "SR", "success rate",
                                            "MRP half-width", "delay half-width")},
            commit=commit, commits=commits,
            check=check_numbers(policy, scene, validation, step_cap), log=log_file.name,
            kind=config.robot, n_validation=config.dense.n, resumed=state["resumed"],
            **({} if state["warm_start"] is None else {"warm_start": state["warm_start"]}))
    files = {p.name: p for p in scratch.iterdir() if p.suffix in (".pt", ".csv")}
    manifest.install(items, files, out_dir, force=force)
    return items


def default_config(robot: str = "grid-sacadrl", seed: int = 0, **overrides) -> PPOTraining:
    """A seed's training as ``crowdnav train ROBOT`` runs it.

    The ego-grid robot's network starts from its path prior, not from a
    trained checkpoint, so it takes PPO's usual learning rate (3e-4) where
    Grid-SA-CADRL, fine-tuning cadrl_ros's weights, takes 1e-4.
    """
    ppo = PPOSettings(lr=3e-4) if robot != "grid-sacadrl" else PPOSettings()
    return PPOTraining(**{"seed": seed, "robot": robot, "ppo": ppo, **overrides})


def _train_one(config, data_home, progress, position):
    """One seed in a worker (a local process or a Dask worker on another machine):
    trained into a scratch folder, returned as its MANIFEST entries and file bytes,
    so the caller writes them into its own ``models/``."""
    with tempfile.TemporaryDirectory(prefix="crowdnav-train-") as scratch:
        items = train_seed(config, data_home, scratch, progress, position, force=True)
        files = {p.name: p.read_bytes() for p in Path(scratch).iterdir()
                 if p.is_file() and not p.name.startswith(".") and p.name != manifest.MANIFEST}
    return items, files


def train_seeds(seeds, data_home=None, out_dir=None, max_hours=None, n_jobs: int = 1,
                progress: bool = True, robot: str = "grid-sacadrl", backend=None,
                scheduler=None, force: bool = False, **settings) -> dict:
    """Train several seeds of a robot, ``n_jobs`` side by side.

    The seeds are independent jobs: local processes (joblib's loky), or the
    workers of a Dask cluster (``backend="dask"``, ``scheduler`` its address,
    as for evaluation: :func:`crowdnav.parallel.use`).  Each worker's model
    cache keeps its checkpoints, so the same command resumes there.
    """
    out_dir = Path(out_dir or manifest.trained_dir())
    caps = {} if max_hours is None else {"max_hours": max_hours}
    configs = [default_config(robot, int(s), **settings, **caps) for s in seeds]
    if n_jobs <= 1 and backend in (None, "loky"):
        items = {}
        for config in configs:
            items.update(train_seed(config, data_home, out_dir, progress, force=force))
        return items
    with parallel.use(backend, scheduler):
        done = joblib.Parallel(n_jobs=int(n_jobs))(
            joblib.delayed(_train_one)(c, data_home, progress, i) for i, c in enumerate(configs))
    items = {}
    for entries, files in done:
        with tempfile.TemporaryDirectory(prefix="crowdnav-train-") as scratch:
            for name, blob in files.items():
                cache.write_bytes(Path(scratch) / name, blob)
            manifest.install(entries, {n: Path(scratch) / n for n in files}, out_dir,
                             force=force)
        items.update(entries)
    return items
