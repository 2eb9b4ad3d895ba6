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
import sys
from pathlib import Path

import joblib
import numpy as np
import pandas as pd
from joblib.parallel import get_active_backend
from tqdm.auto import tqdm

from crowdnav import parallel, provenance, stats
from crowdnav.predictors.base import ExtensionError, ForecastError, is_extension, one_line
from crowdnav.predictors.precomputed import episode_steps, tabled
from crowdnav.sim import DEFAULT_STEP_CAP, ActionError, run_episode

__all__ = ["SEEDS", "bootstrap", "check_arguments", "evaluate", "forecasts_once",
           "saved_records", "summarise", "summary_line"]

COUNTS = ("SR", "SP", "MRP", "held", "swaps")
COLUMNS = ("episode", "start_step", "steps", "optimal_steps", "reached", "timeout",
           "end_of_recording", *COUNTS, "refused_moves")


def _run_chunk(policy, scene, episodes, indices, walkable, step_cap, seeds):
    # One mask serves every episode of the chunk: a policy that changed it in place
    # would change the episodes after its own.
    walkable = walkable.view()
    walkable.flags.writeable = False
    out = []
    for i, seed in zip(indices, seeds):
        episode = episodes[i]
        with _named_failures(policy, int(i), episode.start_step):
            record = run_episode(policy, scene, episode, walkable, step_cap,
                                 rng=np.random.default_rng(seed))
        out.append({"episode": int(i), **record})
    return out


def _extension_of(policy) -> str | None:
    """How a line names the code of someone else's that ``policy`` runs, if any."""
    predictor = getattr(policy, "predictor", None)
    if is_extension(policy):
        return f"policy {getattr(policy, 'name', type(policy).__name__)!r}"
    if is_extension(predictor):
        return f"predictor {getattr(predictor, 'name', type(predictor).__name__)!r}"
    return None


@contextlib.contextmanager
def _named_failures(policy, episode: int, start_step: int):
    """Inside the block (one episode), a failure says in one line which episode
    and step it stopped at and, for an extension's own exception, whose it was.

    crowdnav's own checks (a forecast or an action that is not one) keep their
    type and gain the episode; any other exception of an extension, and its
    ``sys.exit``, become one :class:`~crowdnav.predictors.base.ExtensionError`
    (its stack chained as the cause); a KeyboardInterrupt is reported and
    goes on.
    """
    where = {"step": int(start_step)}
    act = policy.act
    own = "act" in vars(policy)

    def noted(state):
        where["step"] = int(state.t)
        return act(state)

    policy.act = noted
    try:
        yield
    except (ForecastError, ActionError, ExtensionError) as err:
        err.args = (f"episode {episode}: {err}",)
        raise
    except KeyboardInterrupt:
        who = _extension_of(policy)
        if who is not None:  # it may have raised it itself: say where it stopped
            print(f"crowdnav: interrupted in {who}, episode {episode}, step {where['step']}",
                  file=sys.stderr)
        raise
    except SystemExit as err:
        who = _extension_of(policy) or f"policy {getattr(policy, 'name', '?')!r}"
        raise ExtensionError(f"{who}, episode {episode}, step {where['step']}: called "
                             f"sys.exit({err.code!r})") from err
    except Exception as err:
        who = _extension_of(policy)
        if who is None:
            raise
        what = one_line(err)
        if isinstance(err, ValueError) and "read-only" in str(err):
            what = f"tried to change an array it is handed in place; they are read-only ({what})"
        raise ExtensionError(f"{who}, episode {episode}, step {where['step']}: {what}") from err
    finally:
        if own:
            policy.act = act
        else:
            del policy.act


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
    check_arguments(n_jobs=n_jobs, step_cap=step_cap, seed=seed)
    once = forecasts_once(policy, scene, episodes, step_cap) if precompute else \
        contextlib.nullcontext()
    with once:
        return _evaluate(policy, scene, episodes, n_jobs, step_cap, seed, progress, backend)


SEEDS = (0, 2**32 - 1)
"""The seeds ``crowdnav reproduce`` takes: those numpy's legacy ``RandomState``
accepts, which seeds the authors' loop (:mod:`crowdnav.selection`)."""


def _whole(name: str, value) -> int:
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise ValueError(f"{name} must be a whole number, got {value!r}")
    return int(value)


def check_arguments(n_jobs=None, step_cap=None, seed=None, seed_max=None) -> None:
    """Refuse, in one line, arguments of an evaluation that cannot be meant.

    The library's entry points call it (:func:`evaluate` and what runs it,
    :func:`crowdnav.results.run`, :mod:`crowdnav.prerun`), so that a script
    is refused as the command line is, before any work.

    Parameters
    ----------
    n_jobs : int, optional
        1 or more workers, or negative as joblib counts (-1: every core); 0 is
        refused (joblib would fail deep inside, or run nothing).
    step_cap : int, optional
        1 or more steps per episode.
    seed : int, optional
        0 or more (numpy's ``SeedSequence`` takes any), at most ``seed_max``.
    seed_max : int, optional
        :data:`SEEDS`'s end for a seed that also seeds the authors' loop
        (``crowdnav reproduce``).

    Raises
    ------
    ValueError
    """
    if n_jobs is not None and _whole("n_jobs", n_jobs) == 0:
        raise ValueError("n_jobs must be 1 or more, or -1 for every core; got 0")
    if step_cap is not None and _whole("step_cap", step_cap) <= 0:
        raise ValueError(f"step_cap must be 1 or more steps per episode, got {step_cap}")
    if seed is not None and _whole("seed", seed) < 0:
        raise ValueError(f"seed must be 0 or more, got {seed}")
    if seed is not None and seed_max is not None and seed > seed_max:
        raise ValueError(f"seed must be 0..{seed_max} (numpy's RandomState, which seeds the "
                         f"authors' loop, takes no more), got {seed}")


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
    with _sent_once(backend, scene, episodes), parallel.watched(backend):
        pool = joblib.Parallel(n_jobs=n_jobs, backend=backend, return_as="generator")
        results = pool(tasks)
        if progress:
            results = tqdm(results, total=len(chunks), desc=getattr(policy, "name", "episodes"))
        records = [r for chunk in results for r in chunk]
    return pd.DataFrame(records, columns=list(COLUMNS))


def saved_records(path, episodes, expected: dict, what: str | None = None):
    """Records :func:`evaluate` returned and a notebook saved
    (:func:`crowdnav.provenance.write_records`), if they are the evaluation
    ``expected`` describes; None otherwise.

    The provenance the file states (policy, model file, code, episodes, scene,
    seed, step cap) is compared with ``expected``
    (:func:`crowdnav.provenance.of` of the evaluation the caller would run),
    and the rows with the episodes (number, start step, optimal steps).  A
    file that states no provenance, or other provenance, is not taken: one
    line on stderr says why, and the caller evaluates again.  Notebook 05
    takes notebook 04's records this way instead of running the same
    evaluations again.

    Parameters
    ----------
    path : path-like
    episodes : crowdnav.sim.EpisodeSet
    expected : dict
        :func:`crowdnav.provenance.of` of the evaluation wanted.
    what : str, optional
        How the line names the evaluation (by default the file's name).

    Returns
    -------
    pandas.DataFrame or None
        As :func:`evaluate` returned it (same columns and dtypes).
    """
    what = f"evaluating {what or Path(path).name}"
    try:
        records, stated = provenance.read_records(path)
    except FileNotFoundError:
        return None
    except ValueError as err:
        provenance.say_recomputed(what, str(err))
        return None
    why = provenance.mismatch(stated, expected)
    if why is None and (list(records.columns) != list(COLUMNS) or len(records) != len(episodes)
                        or not ((records["episode"].to_numpy() == np.arange(len(episodes))).all()
                                and (records["start_step"].to_numpy()
                                     == episodes.start_step).all()
                                and (records["optimal_steps"].to_numpy()
                                     == episodes.optimal_steps).all())):
        why = "its rows are not of these episodes"
    if why is not None:
        provenance.say_recomputed(what, f"{path} {why}")
        return None
    return records


def summarise(records) -> dict:
    """The summary of :func:`evaluate`'s records.

    Returns
    -------
    dict
        ``episodes, delay (%)`` (the paper's), ``mean delay per episode
        (%)`` (over reached episodes with a non-zero optimal length),
        ``success rate, timeouts, end of recording`` and the totals of
        ``SR, SP, MRP, held, swaps``.  Of no records (no rows): 0 episodes,
        NaN rates and delays, zero counts.

    Raises
    ------
    ValueError
        For records that lack a column :func:`evaluate` gives (naming it).
    """
    if len(records) == 0:
        return {"episodes": 0, "delay (%)": float("nan"),
                "mean delay per episode (%)": float("nan"), "success rate": float("nan"),
                "timeouts": 0, "end of recording": 0, **dict.fromkeys(COUNTS, 0)}
    missing = [c for c in ("steps", "optimal_steps", "reached", "timeout", "end_of_recording",
                           *COUNTS) if c not in getattr(records, "columns", ())]
    if missing:
        raise ValueError(f"these are not evaluate()'s records: no column {', '.join(missing)}")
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
