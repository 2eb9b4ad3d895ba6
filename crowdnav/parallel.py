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

Local workers die with the process that started them, however it ends: a
process killed outright (SIGKILL, as the out-of-memory killer kills) runs no
clean-up, and loky's workers would go on with their episodes for minutes.
Each worker therefore watches its parent (:func:`die_with_parent`).
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import signal
import sys
import threading
import time
import warnings

import joblib
from joblib.parallel import get_active_backend

__all__ = ["BACKENDS", "IN_PROCESS_BELOW", "die_with_parent", "jobs_for", "map_jobs", "use",
           "watched"]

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


WATCH_EVERY = 0.2
"""Seconds between two looks of a worker at its parent."""

_PR_SET_PDEATHSIG = 1  # linux/prctl.h
_watching: list = []  # the parent this process watches, once watching


def die_with_parent(parent: int | None = None, group: bool = False) -> None:
    """End this process (SIGKILL) as soon as its parent process has ended.

    Two mechanisms, because either alone has a gap.  On Linux the kernel
    sends the signal itself when the parent ends (``prctl(PR_SET_PDEATHSIG)``,
    prctl(2)), at once and whatever this process is doing; but it is tied to
    the parent's *thread* that started this one.  A daemon thread also looks
    every :data:`WATCH_EVERY` seconds whether this process was handed to
    another parent (``os.getppid()`` changes when the parent ends, on every
    POSIX system), which is what counts.

    Parameters
    ----------
    parent : int, optional
        The parent's pid (default: the parent now).  If this process is already
        another's and ``parent`` is gone, the parent ended before the watch
        began: it ends at once.  (If ``parent`` lives on, this process was
        started by another one, which it watches instead.)
    group : bool
        End this process's whole process group, not only this process: for a
        job that leads a group of its own workers (``crowdnav reproduce``'s
        background jobs).
    """
    if not hasattr(os, "getppid") or _watching:
        return
    parent = os.getppid() if parent is None else int(parent)
    if os.getppid() != parent:
        if not _alive(parent):
            _end(group)
        parent = os.getppid()
    _watching.append(parent)
    if sys.platform.startswith("linux") and not group:
        try:
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(_PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)
        except (OSError, AttributeError):
            pass  # the thread below still watches
    if os.getppid() != parent:  # it ended while the signal was being set up
        _end(group)
    threading.Thread(target=_watch, args=(parent, group), daemon=True,
                     name="crowdnav-watch-parent").start()


def _watch(parent: int, group: bool) -> None:
    while os.getppid() == parent:
        time.sleep(WATCH_EVERY)
    _end(group)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # someone else's, but there
        return True
    return True


def _end(group: bool) -> None:
    if group and hasattr(os, "killpg"):
        os.killpg(os.getpgrp(), signal.SIGKILL)
    os.kill(os.getpid(), getattr(signal, "SIGKILL", signal.SIGTERM))


def _loky():
    """joblib's local processes, each worker watching the process that asked for it."""
    return joblib.parallel_config(backend="loky", initializer=die_with_parent,
                                  initargs=(os.getpid(),))


def watched(backend=None):
    """A block in which joblib's local processes watch the process that asked
    for them (:func:`die_with_parent`), for callers that did not go through
    :func:`use`; any other backend is left as it is."""
    if backend is None and _default_backend():
        return _loky()
    return contextlib.nullcontext()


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
        with _loky() if _default_backend() else contextlib.nullcontext():
            return joblib.Parallel(n_jobs=n_jobs)(joblib.delayed(func)(item, *args, **kwargs)
                                                  for item, kwargs in jobs)


def _default_backend() -> bool:
    """Whether joblib's active backend is its default of local processes."""
    return type(get_active_backend()[0]).__name__ == "LokyBackend"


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
    return _loky()
