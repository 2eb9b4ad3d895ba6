"""Run a policy over an episode set, in parallel, into per-episode records and a summary.

The delay follows the paper (section V-B) and docs/design.md:
``D = (sum of steps taken / sum of optimal steps - 1) * 100%`` over the
episodes that reached the goal; the per-episode mean delay, the success
rate, the timeouts and the collision totals are reported beside it.

Episodes are independent, so they are split into chunks and run with
joblib; every episode gets its own random generator spawned from one
:class:`numpy.random.SeedSequence`, so the records are the same whatever
the number of workers.

The recorded pedestrians never react to the robot, so a deterministic
predictor's forecast at a step is the same in every episode that passes it:
:func:`evaluate` builds the policy's forecasts once per step before the
episodes run (:func:`forecasts_once`), which gives the records of asking the
predictor at every step of every episode, only faster.
"""

from __future__ import annotations

import contextlib

import joblib
import numpy as np
import pandas as pd
from joblib.parallel import get_active_backend
from tqdm.auto import tqdm

from crowdnav import parallel, stats
from crowdnav.predictors.precomputed import episode_steps, tabled
from crowdnav.sim import DEFAULT_STEP_CAP, run_episode

__all__ = ["bootstrap", "evaluate", "forecasts_once", "saved_records",
           "summarise", "summary_line"]

COUNTS = ("SR", "SP", "MRP", "held", "swaps")
COLUMNS = ("episode", "start_step", "steps", "optimal_steps", "reached", "timeout",
           "end_of_recording", *COUNTS, "refused_moves")


def _run_chunk(policy, scene, episodes, indices, walkable, step_cap, seeds):
    out = []
    for i, seed in zip(indices, seeds):
        record = run_episode(policy, scene, episodes[i], walkable, step_cap,
                             rng=np.random.default_rng(seed))
        out.append({"episode": int(i), **record})
    return out


def _local_pool() -> bool:
    """Whether joblib's active backend is its default of local processes."""
    return type(get_active_backend()[0]).__name__ == "LokyBackend"


def _sent_once(backend, *shared):
    """On a Dask cluster, scatter the big read-only arguments (the scene is tens
    of MB) to the workers once instead of shipping them with every chunk.  Never
    the policy: it keeps per-episode state, and the threads of one worker would
    share a scattered copy."""
    active, _ = get_active_backend()
    if backend is None and type(active).__name__ == "DaskDistributedBackend":
        return joblib.parallel_config(backend="dask", scatter=list(shared))
    return contextlib.nullcontext()


@contextlib.contextmanager
def forecasts_once(policy, scene, episodes, step_cap: int = DEFAULT_STEP_CAP):
    """Inside the block, ``policy`` asks a table of its predictor's forecasts.

    The one place where an evaluation's forecasts enter.  A policy that
    asks its predictor for nothing but the occupancy forecast at the
    current step (``asks_occupancy_only``, as
    :class:`~crowdnav.policies.DStarLitePolicy` does) gets, for the block,
    :func:`crowdnav.predictors.precomputed.tabled` of its predictor: the
    forecasts of every step the episodes can reach, computed once (in one
    vectorised pass where the predictor has one).  Afterwards the policy
    has its own predictor back.  Any other policy or predictor runs as it
    is, asked step by step.

    Yields
    ------
    The predictor the policy asks (None for a policy without one).
    """
    predictor = getattr(policy, "predictor", None)
    if not getattr(policy, "asks_occupancy_only", False) or predictor is None or len(episodes) == 0:
        yield predictor
        return
    table = tabled(predictor, scene, episode_steps(episodes, scene, step_cap))
    policy.predictor = table
    try:
        yield table
    finally:
        policy.predictor = predictor


def evaluate(policy, scene, episodes, n_jobs: int = 1, step_cap: int = DEFAULT_STEP_CAP,
             seed: int = 0, progress: bool = False, backend: str | None = None,
             precompute: bool = True):
    """Run ``policy`` on every episode.

    Parameters
    ----------
    policy : crowdnav.policies.Policy
    scene : crowdnav.sim.Scene
    episodes : crowdnav.sim.EpisodeSet
    n_jobs : int, default 1
        joblib workers (processes); ``-1`` for all cores.  Below
        :data:`crowdnav.parallel.IN_PROCESS_BELOW` episodes on local
        processes, one.
    step_cap : int
    seed : int
        Root of the per-episode generators (for stochastic policies).
    progress : bool
        A progress bar over chunks of episodes.
    backend : str, optional
        A joblib backend name; by default the one :func:`crowdnav.parallel.use`
        set, else ``"loky"`` (local processes).
    precompute : bool, default True
        Compute the policy's forecasts once per step before the episodes
        (:func:`forecasts_once`).  False asks the predictor at every step
        of every episode: the same records, slower (the reference the tests
        compare with).

    Returns
    -------
    pandas.DataFrame
        One row per episode, in episode order: ``episode, start_step, steps,
        optimal_steps, reached, timeout, end_of_recording, SR, SP, MRP,
        held, swaps, refused_moves``.
    """
    once = forecasts_once(policy, scene, episodes, step_cap) if precompute else \
        contextlib.nullcontext()
    with once:
        return _evaluate(policy, scene, episodes, n_jobs, step_cap, seed, progress, backend)


def _evaluate(policy, scene, episodes, n_jobs, step_cap, seed, progress, backend):
    n = len(episodes)
    walkable = episodes.walkable_for(scene)
    seeds = np.random.SeedSequence(seed).spawn(n)
    if backend is None and _local_pool():
        n_jobs = parallel.jobs_for(n, n_jobs)  # shipping the scene costs more than few save
    workers = joblib.effective_n_jobs(n_jobs)
    n_chunks = min(n, max(1, workers * 8)) if n else 0
    chunks = [c for c in np.array_split(np.arange(n), n_chunks)] if n else []
    tasks = (joblib.delayed(_run_chunk)(policy, scene, episodes, c.tolist(), walkable, step_cap,
                                        [seeds[i] for i in c]) for c in chunks)
    with _sent_once(backend, scene, episodes):
        pool = joblib.Parallel(n_jobs=n_jobs, backend=backend, return_as="generator")
        results = pool(tasks)
        if progress:
            results = tqdm(results, total=len(chunks), desc=getattr(policy, "name", "episodes"))
        records = [r for chunk in results for r in chunk]
    return pd.DataFrame(records, columns=list(COLUMNS))


def saved_records(path, episodes):
    """Records :func:`evaluate` returned and a notebook saved as CSV, if they are
    of these ``episodes``; None otherwise (no file, or other episodes).

    An evaluation is checked against the episodes by their number, start step
    and optimal steps; the policy is the caller's to match (same policy, same
    forecasts, same seed).  Notebook 05 takes notebook 04's held-out D* Lite
    records this way instead of running the same evaluation again.

    Returns
    -------
    pandas.DataFrame or None
        As :func:`evaluate` returned it (same columns and dtypes).
    """
    try:
        records = pd.read_csv(path)
    except FileNotFoundError:
        return None
    if list(records.columns) != list(COLUMNS) or len(records) != len(episodes):
        return None
    same = ((records["episode"].to_numpy() == np.arange(len(episodes))).all()
            and (records["start_step"].to_numpy() == episodes.start_step).all()
            and (records["optimal_steps"].to_numpy() == episodes.optimal_steps).all())
    return records if same else None


def summarise(records) -> dict:
    """The summary of :func:`evaluate`'s records.

    Returns
    -------
    dict
        ``episodes, delay (%)`` (the paper's), ``mean delay per episode
        (%)`` (over reached episodes with a non-zero optimal length),
        ``success rate, timeouts, end of recording`` and the totals of
        ``SR, SP, MRP, held, swaps``.
    """
    reached = records[records["reached"]]
    optimal = reached["optimal_steps"].sum()
    delay = (reached["steps"].sum() / optimal - 1) * 100 if optimal else float("nan")
    positive = reached[reached["optimal_steps"] > 0]
    per_episode = ((positive["steps"] / positive["optimal_steps"] - 1) * 100).mean()
    summary = {
        "episodes": len(records),
        "delay (%)": float(delay),
        "mean delay per episode (%)": float(per_episode) if len(positive) else float("nan"),
        "success rate": float(records["reached"].mean()) if len(records) else float("nan"),
        "timeouts": int(records["timeout"].sum()),
        "end of recording": int(records["end_of_recording"].sum()),
    }
    summary.update({k: int(records[k].sum()) for k in COUNTS})
    return summary


BOOTSTRAPPED = ("delay (%)", "mean delay per episode (%)", "success rate", "timeouts",
                *COUNTS)
"""The statistics :func:`bootstrap` gives intervals of."""


def bootstrap(records, n_resamples: int = 2000, level: float = 0.95, seed: int = 0):
    """Percentile bootstrap intervals of the summary statistics, over episodes
    (:func:`crowdnav.stats.bootstrap`, the one bootstrap).

    Parameters
    ----------
    records : pandas.DataFrame
        From :func:`evaluate`.
    n_resamples : int
    level : float
        Coverage of the interval, in ``(0, 1)``.
    seed : int

    Returns
    -------
    pandas.DataFrame
        Indexed by statistic (:data:`BOOTSTRAPPED`: ``delay (%)``, ``mean
        delay per episode (%)``, ``success rate``, ``timeouts``, ``SR``,
        ``SP``, ``MRP``, ``held``, ``swaps``), columns ``low`` and ``high``.
    """
    if len(records) == 0:
        raise ValueError("no records to resample")
    intervals = stats.bootstrap(records, BOOTSTRAPPED, n_resamples, level, seed)
    return pd.DataFrame({key: {"low": float(low), "high": float(high)}
                         for key, (low, high) in intervals.items()}).T


def summary_line(summary: dict) -> str:
    """:func:`summarise`'s numbers in one line, for the command line."""
    keys = ["episodes", "delay (%)", "mean delay per episode (%)", "success rate", "timeouts",
            "SR", "SP", "MRP", "held", "swaps"]
    return "  ".join(f"{k}={summary[k]:.4g}" if isinstance(summary[k], float)
                     and not np.isnan(summary[k]) else f"{k}={summary[k]}" for k in keys)
