"""Run a policy over an episode set, in parallel, into per-episode records and a summary.

The delay follows the paper (section V-B) and DESIGN.md:
``D = (sum of steps taken / sum of optimal steps - 1) * 100%`` over the
episodes that reached the goal; the per-episode mean delay, the success
rate, the timeouts and the collision totals are reported beside it.

Episodes are independent, so they are split into chunks and run with
joblib; every episode gets its own random generator spawned from one
:class:`numpy.random.SeedSequence`, so the records are the same whatever
the number of workers.
"""

from __future__ import annotations

import numpy as np

from crowdnav.sim import DEFAULT_STEP_CAP, run_episode

__all__ = ["evaluate", "summarise"]

COUNTS = ("SR", "SP", "MRP", "held", "swaps")


def _run_chunk(policy, scene, episodes, indices, walkable, step_cap, seeds):
    out = []
    for i, seed in zip(indices, seeds):
        record = run_episode(policy, scene, episodes[i], walkable, step_cap,
                             rng=np.random.default_rng(seed))
        out.append({"episode": int(i), **record})
    return out


def evaluate(policy, scene, episodes, n_jobs: int = 1, step_cap: int = DEFAULT_STEP_CAP,
             seed: int = 0, progress: bool = False, backend: str | None = None):
    """Run ``policy`` on every episode.

    Parameters
    ----------
    policy : crowdnav.policies.Policy
    scene : crowdnav.sim.Scene
    episodes : crowdnav.sim.EpisodeSet
    n_jobs : int, default 1
        joblib workers (processes); ``-1`` for all cores.
    step_cap : int
    seed : int
        Root of the per-episode generators (for stochastic policies).
    progress : bool
        A progress bar over chunks of episodes.
    backend : str, optional
        A joblib backend name (``"loky"`` by default).

    Returns
    -------
    pandas.DataFrame
        One row per episode, in episode order: ``episode, start_step, steps,
        optimal_steps, reached, timeout, end_of_recording, SR, SP, MRP,
        held, swaps, refused_moves``.
    """
    import joblib
    import pandas as pd

    n = len(episodes)
    walkable = episodes.walkable_for(scene)
    seeds = np.random.SeedSequence(seed).spawn(n)
    workers = joblib.effective_n_jobs(n_jobs)
    n_chunks = min(n, max(1, workers * 8)) if n else 0
    chunks = [c for c in np.array_split(np.arange(n), n_chunks)] if n else []
    tasks = (joblib.delayed(_run_chunk)(policy, scene, episodes, c.tolist(), walkable, step_cap,
                                        [seeds[i] for i in c]) for c in chunks)
    parallel = joblib.Parallel(n_jobs=n_jobs, backend=backend, return_as="generator")
    results = parallel(tasks)
    if progress:
        from tqdm.auto import tqdm

        results = tqdm(results, total=len(chunks), desc=getattr(policy, "name", "episodes"))
    records = [r for chunk in results for r in chunk]
    columns = ["episode", "start_step", "steps", "optimal_steps", "reached", "timeout",
               "end_of_recording", *COUNTS, "refused_moves"]
    return pd.DataFrame(records, columns=columns)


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
