"""Where crowdnav's parallel work runs: local processes, or a Dask cluster.

Every evaluation goes through :func:`joblib.Parallel` (see
:func:`crowdnav.evaluate.evaluate`), so the choice of machine is joblib's
backend, set once::

    from crowdnav import parallel
    parallel.use("dask", "tcp://scheduler:8786")   # or use() for local processes

``use`` returns joblib's ``parallel_config``: it holds for the rest of the
session (a notebook), or only inside ``with parallel.use(...):``.  The
records do not depend on the backend or the number of workers, because every
episode draws from its own seeded generator.

``crowdnav reproduce --backend dask --scheduler ADDRESS`` and ``crowdnav
evaluate --backend dask --scheduler ADDRESS`` call it for you.
"""

from __future__ import annotations

import warnings

import joblib

__all__ = ["BACKENDS", "IN_PROCESS_BELOW", "jobs_for", "map_jobs", "use"]

BACKENDS = ("loky", "dask")

IN_PROCESS_BELOW = 100
"""Fewer episodes than this run in the calling process whatever ``n_jobs`` says.

A worker's set-up is not repaid by a few episodes: an evaluation ships the
scene (some 30 MB) and the policy with every chunk, and a run of the authors'
loop builds its crowds once per worker (several seconds).  The records are
the same either way (every episode draws from its own seeded stream)."""

_clients: dict = {}  # one Client per scheduler address, kept alive for the session


def _client(scheduler):
    try:
        from distributed import Client
    except ImportError as err:  # pragma: no cover - distributed is in the lock
        raise ImportError("the dask backend needs the 'distributed' package") from err
    key = scheduler if isinstance(scheduler, str) else id(scheduler)
    client = _clients.get(key)
    if client is None or client.status not in ("running", "connecting"):
        try:
            client = Client(scheduler, timeout="10s")
        except OSError as err:
            raise ConnectionError(
                f"could not reach a Dask scheduler at {scheduler!r}: {err}. Start one "
                "(`dask scheduler`, then `dask worker ADDRESS`) or pass its address"
            ) from err
        _clients[key] = client
    return client


def jobs_for(n_episodes: int, n_jobs: int) -> int:
    """``n_jobs``, or 1 below :data:`IN_PROCESS_BELOW` episodes."""
    return 1 if n_episodes < IN_PROCESS_BELOW else n_jobs


def map_jobs(func, jobs, n_jobs: int, *args) -> list:
    """``[func(item, *args, **kwargs) for item, kwargs in jobs]``, over ``n_jobs``
    processes (joblib's local pool)."""
    if n_jobs <= 1:
        return [func(item, *args, **kwargs) for item, kwargs in jobs]
    with warnings.catch_warnings():
        # loky says so when it replaces an idle worker of its reused pool;
        # the results are unaffected, and the notice would make a notebook's
        # output differ from run to run.
        warnings.filterwarnings("ignore", message="A worker stopped while some jobs")
        return joblib.Parallel(n_jobs=n_jobs)(joblib.delayed(func)(item, *args, **kwargs)
                                              for item, kwargs in jobs)


def use(backend: str | None = None, scheduler=None):
    """Run crowdnav's joblib work on ``backend``.

    Parameters
    ----------
    backend : {"loky", "dask"} or None
        None or ``"loky"``: local worker processes (joblib's default).
        ``"dask"``: the workers of the Dask cluster at ``scheduler``.
    scheduler : str or distributed.LocalCluster, optional
        The scheduler's address (``"tcp://host:8786"``) or a cluster object;
        required for ``"dask"``.

    Returns
    -------
    joblib.parallel_config
        In force from now on; use it in a ``with`` statement to limit it to a
        block.
    """
    backend = backend or "loky"
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {', '.join(BACKENDS)}, got {backend!r}")
    if backend == "dask":
        if scheduler is None:
            raise ValueError("the dask backend needs a scheduler address (--scheduler)")
        _client(scheduler)
        return joblib.parallel_config(backend="dask")
    if scheduler is not None:
        raise ValueError("--scheduler is only meaningful with --backend dask")
    return joblib.parallel_config(backend="loky")
