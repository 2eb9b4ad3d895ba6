"""``crowdnav reproduce``: run the notebooks in order with papermill.

Each notebook under ``notebooks/`` named ``NN_name.ipynb`` is executed into
the output folder (``build/notebooks/`` by default) with the parameters it
declares in its cell tagged ``parameters`` (docs/design.md: ``smoke``, ``seed``,
``n_jobs``, ...), and written again as HTML (``build/html/`` by default, through
nbconvert) so that it can be read in a browser, every figure in place, without
Jupyter.  The run stops at the first failing notebook and says which cell
failed and where the partly executed copy is.

A full run writes its figures and tables into ``figures/`` (committed); a
smoke run writes them into ``build/smoke/figures/`` so it never overwrites
the full-scale results.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import tempfile
import textwrap
import time
from dataclasses import dataclass
from pathlib import Path

from crowdnav.cache import check_writable_dir, write_text
from crowdnav.data import checkout_root
from crowdnav.data import get_data_home as locate_data_home
from crowdnav.outputs import check_not_source

__all__ = ["NotebookFailed", "discover", "run"]


class NotebookFailed(RuntimeError):
    """A notebook raised; names the notebook, the cell and the partial output."""


@dataclass
class Result:
    notebook: Path
    output: Path
    seconds: float
    html: Path | None = None


def notebooks_dir() -> Path:
    return checkout_root() / "notebooks"


def discover(folder: Path | None = None, only=None) -> list[Path]:
    """The notebooks to run, in order.

    Parameters
    ----------
    folder : pathlib.Path, optional
        Default: ``notebooks/`` in the checkout.
    only : iterable of str, optional
        Keep the notebooks whose name starts with one of these (``"01"`` or
        ``"01_data"``).
    """
    folder = Path(folder) if folder is not None else notebooks_dir()
    found = sorted(p for p in folder.glob("[0-9][0-9]_*.ipynb"))
    if not found:
        raise FileNotFoundError(f"no notebooks NN_*.ipynb in {folder}")
    if only is not None:
        only = [str(o).strip() for o in only]
        # "0" or "" would select every notebook: a prefix names one notebook.
        vague = [o for o in only if not re.fullmatch(r"\d\d(_\w*)?", o)]
        if vague or not only:
            raise ValueError(f"--only takes notebook numbers (two digits, e.g. 01 03) or "
                             f"names (01_data), got {vague or only}")
        unknown = [o for o in only if not any(p.name.startswith(o) for p in found)]
        if unknown:
            names = ", ".join(p.stem for p in found)
            raise ValueError(f"no notebook matches {unknown}; there are: {names}")
        found = [p for p in found if any(p.name.startswith(o) for o in only)]
    return found


def _declared_parameters(notebook: Path) -> set[str]:
    import papermill

    return set(papermill.inspect_notebook(str(notebook)))


def _failure(notebook: Path, output: Path, err) -> NotebookFailed:
    import nbformat

    cell_text = ""
    try:
        nb = nbformat.read(output, as_version=4)
        code = [c for c in nb.cells if c.cell_type == "code"]
        for i, cell in enumerate(code, start=1):
            if any(o.get("output_type") == "error" for o in cell.get("outputs", [])):
                first = cell.source.strip().splitlines()[:1]
                cell_text = f"code cell {i} ({first[0][:60]!r})" if first else f"code cell {i}"
                break
    except Exception:  # the partial notebook is a courtesy; the error below is not
        pass
    where = cell_text or f"cell {getattr(err, 'cell_index', '?')}"
    what = f"{getattr(err, 'ename', type(err).__name__)}: {getattr(err, 'evalue', err)}"
    return NotebookFailed(
        f"{notebook.name} failed in {where}: {what}\n"
        f"The partly executed notebook is {output}."
    )


def run(
    only=None,
    smoke: bool = False,
    seed: int = 0,
    n_jobs: int = 1,
    output_dir: os.PathLike | str | None = None,
    figures_dir: os.PathLike | str | None = None,
    html_dir: os.PathLike | str | None = None,
    data_home: os.PathLike | str | None = None,
    fetch_missing: bool = True,
    notebooks: os.PathLike | str | None = None,
    backend: str | None = None,
    scheduler: str | None = None,
    extra=(),
    retrain: bool = False,
    log=print,
) -> list[Result]:
    """Execute the notebooks in order.

    Parameters
    ----------
    only : iterable of str, optional
        Notebook prefixes to run (default: all).
    smoke : bool
        The fast configuration (CI); figures go to ``build/smoke/figures``.
    seed, n_jobs : int
        Passed to every notebook that declares them.
    output_dir : path-like, optional
        Where executed notebooks go (default ``build/notebooks``, or
        ``build/smoke/notebooks`` for a smoke run).
    figures_dir : path-like, optional
        Where figures and tables go (default as above).
    html_dir : path-like, optional
        Where the HTML copy of each executed notebook goes (default
        ``build/html``, or ``build/smoke/html`` for a smoke run).
    data_home : path-like, optional
        The data home; missing data sets are fetched first unless
        ``fetch_missing`` is False.
    backend, scheduler : str, optional
        Passed to the notebooks that declare them, which hand them to
        :func:`crowdnav.parallel.use` (``"dask"`` and a scheduler address run
        their episodes on a Dask cluster).
    extra : sequence of str
        ``"module:ClassName"`` predictors or policies of your own, for the
        notebooks that declare ``extra`` (05 adds them to its tables); the
        current folder is put on the kernels' ``PYTHONPATH`` so they import.
        Each is imported (not constructed) before the first notebook runs.
    retrain : bool
        Train Behavior-CNN and Grid-SA-CADRL again at the run's budgets
        (into the model cache, never over ``models/``) instead of loading the
        pinned models of ``models/``, whose sha256 is checked first.

    Raises
    ------
    NotebookFailed
        At the first notebook that raises.
    ValueError
        Before any notebook, for an ``extra`` that does not import.
    crowdnav.data.DataError
        When a data set in the data home does not verify (``fetch_missing``).
    """
    from crowdnav.evaluate import SEEDS, check_arguments  # joblib, pandas: not at import

    check_arguments(n_jobs=n_jobs, seed=seed, seed_max=SEEDS[1])  # before any notebook
    root = checkout_root()
    build = root / "build" / ("smoke" if smoke else "")
    # The HTML goes beside the executed notebooks when they go elsewhere, so a
    # run told where to write (a test's temporary folder) writes nothing here.
    if html_dir:
        html_dir = Path(html_dir)
    else:
        html_dir = Path(output_dir) / "html" if output_dir else build / "html"
    output_dir = Path(output_dir) if output_dir else build / "notebooks"
    if figures_dir:
        figures = Path(figures_dir)
    else:
        figures = build / "figures" if smoke else root / "figures"
    if html_dir.parent == output_dir:
        build = output_dir  # and the background jobs' logs likewise
    home = locate_data_home(data_home)
    todo = discover(Path(notebooks) if notebooks else None, only)
    # Before any work: an unwritable folder would otherwise fail after a notebook ran,
    # and one among the sources would take executed copies over the notebooks.
    for folder, option in ((output_dir, "--output"), (figures, "--figures"),
                           (html_dir, "--html")):
        check_writable_dir(folder, option)
        check_not_source(folder, option, sources=[todo[0].parent])
    if extra:
        from crowdnav.experiment import extension_class

        # Now, not when notebook 05 reaches them after the others have run.
        for spec in extra:
            extension_class(spec)
        if not any("extra" in _declared_parameters(p) for p in todo):
            log(f"note: --extra is ignored: none of {', '.join(p.stem for p in todo)} "
                "takes extensions (notebook 05 does)")

    if fetch_missing:
        from crowdnav import fetch
        from crowdnav.data import DataError

        missing = [name for name, problems in fetch.status(home).items() if problems]
        if missing:
            log(f"fetching {', '.join(missing)} into {home}")
            try:
                fetch.fetch(missing, home)
            except DataError as err:
                raise DataError(
                    f"{err} Or pass --no-fetch to run on the data as it is, at the risk of "
                    "figures and tables that are not the pinned data's.", err.path) from None

    # The kernels inherit the environment: absolute paths, since they run in
    # the notebooks' folder.
    os.environ["CROWDNAV_DATA"] = str(home)
    os.environ["CROWDNAV_FIGURES"] = str(figures.absolute())
    output_dir.mkdir(parents=True, exist_ok=True)
    figures.mkdir(parents=True, exist_ok=True)
    html_dir.mkdir(parents=True, exist_ok=True)

    started = time.time()
    if backend or scheduler:
        from crowdnav import parallel

        parallel.use(backend, scheduler)  # fail here, before any notebook, if unreachable
    if extra:
        os.environ["PYTHONPATH"] = os.pathsep.join(
            p for p in [os.getcwd(), os.environ.get("PYTHONPATH")] if p)
    values = {"smoke": smoke, "seed": seed, "n_jobs": n_jobs, "backend": backend,
              "scheduler": scheduler, "extra": list(extra), "retrain": bool(retrain)}
    if not retrain:
        _check_pinned(todo)
    background = []
    if not retrain and any(p.name.startswith("03") for p in todo):
        background.append(_start_forests(seed, smoke, n_jobs, build / "forests.log", log))
    if not retrain and any(p.name[:2] in ("04", "05", "06") for p in todo):
        background.append(_start_prerun(seed, smoke, n_jobs, build / "rl_records.log", log))
    if retrain and any(p.name.startswith("04") for p in todo):
        background.append(_start_training(seed, smoke, build / "grid_sacadrl_training.log", log))
    if any(p.name.startswith("05") for p in todo) and hasattr(os, "nice"):
        background.append(_start_authors_loops(seed, smoke, n_jobs,
                                               build / "authors_loops.log", log))
    try:
        with tempfile.TemporaryDirectory(prefix="crowdnav-kernel-") as sockets:
            results = _run_all(todo, values, output_dir, html_dir, _local_kernels(sockets), log)
    finally:
        for job in background:
            _finish_background(job, log)
    written = sorted(p for p in figures.iterdir() if p.is_file() and p.stat().st_mtime >= started)
    log(f"wrote {plural(len(written), 'figure or table', 'figures and tables')} into "
        f"{figures}:")
    for p in written:
        log(f"  {p.name}")
    if results:
        log(f"read the executed notebooks in a browser: {html_dir}/*.html")
    return results


def _check_pinned(todo) -> None:
    """Fail before any notebook when a file of the pinned set is missing or changed: every
    weights file and log the MANIFEST lists (:func:`crowdnav.training.manifest.verify_all`)."""
    from crowdnav.training import manifest

    if any(p.name[:2] in ("04", "05") for p in todo):
        entries = manifest.read_manifest()
        if not any(e.get("kind") == "grid-sacadrl" for e in entries.values()):
            raise manifest.ModelFileError("models/MANIFEST lists no Grid-SA-CADRL: train it "
                                          "with `crowdnav train grid-sacadrl` or run "
                                          "`crowdnav reproduce --retrain`")
    manifest.verify_all()


def _start_training(seed: int, smoke: bool, log_file: Path, log):
    """Start training Grid-SA-CADRL in a background process.

    Notebook 04 needs the trained weights, but nothing the notebooks before
    it make, and training runs on one core: started now, it runs beside
    notebooks 01-03, and notebook 04 waits for it (``experiment.grid_sacadrl``
    holds a lock while it trains) and loads its weights.  Weights already in
    the model cache are only checked.  Its progress bar and the validation
    rows of its training log go to ``log_file``.  It runs at a low priority
    (niceness 10): the networks notebook 03 trains come first, and the
    training takes the core notebook 03 leaves idle while it waits for the
    last of them.
    """
    code = ("from crowdnav import experiment; "
            f"experiment.grid_sacadrl(experiment.load_scene(), smoke={bool(smoke)}, "
            f"seed={int(seed)}, progress=True)")
    log(f"training Grid-SA-CADRL in the background for notebook 04 (log: {log_file})")
    return _start_background(code, log_file, "notebook 04 trained the policy itself",
                             niceness=10)


def _start_forests(seed: int, smoke: bool, n_jobs: int, log_file: Path, log):
    """Start fitting notebook 03's random forests in a background process
    (:func:`crowdnav.forests.fit_all`, with the recorded search's parameters).

    They need only the data, and fitting them is most of notebook 03's
    processor time: started now, they run beside notebooks 01-02 and the
    first cells of 03, and notebook 03 waits for each (a lock) and loads it.
    At the default niceness, ahead of the authors' loop: notebooks 03-05
    need the forests first.
    """
    code = ("from crowdnav import forests; "
            f"forests.fit_all(smoke={bool(smoke)}, seed={int(seed)}, n_jobs={int(n_jobs)})")
    log(f"fitting the random forests for notebook 03 in the background (log: {log_file})")
    return _start_background(code, log_file, "notebook 03 fitted them itself")


def _start_prerun(seed: int, smoke: bool, n_jobs: int, log_file: Path, log):
    """Start notebooks 04-06's runs of the pinned deep-RL robots in a background
    process (:func:`crowdnav.prerun.run_all`), which the notebooks then take.

    They read only the data and ``models/``, and are most of notebook 04's
    processor time.  At the default niceness: a notebook that waits for one
    of them must not wait behind other work on the machine (the authors'
    loop, which notebook 05 needs last, stays at the lowest priority).
    """
    code = ("from crowdnav import prerun; "
            f"prerun.run_all(smoke={bool(smoke)}, seed={int(seed)}, n_jobs={int(n_jobs)})")
    log(f"running the deep-RL robots for notebooks 04-06 in the background (log: {log_file})")
    return _start_background(code, log_file, "notebooks 04-06 ran them themselves")


def _start_authors_loops(seed: int, smoke: bool, n_jobs: int, log_file: Path, log):
    """Start notebook 05's runs of the authors' loop in a background process at the
    lowest priority (``experiment.authors_loops``, which notebook 05 then loads).

    They read only the data, and take some 8 minutes of processor time: at
    the lowest priority they use what notebooks 01-04 leave idle (while
    notebook 03 waits for its last network, one core) and barely slow them
    otherwise.
    """
    code = ("from crowdnav import experiment; "
            f"experiment.authors_loops(smoke={bool(smoke)}, seed={int(seed)}, "
            f"n_jobs={int(n_jobs)})")
    log(f"running the authors' loop for notebook 05 in the background, at the lowest priority "
        f"(log: {log_file})")
    return _start_background(code, log_file, "notebook 05 ran it itself", niceness=19)


_EXIT_ON_SIGTERM = """\
import signal, sys
class _Stopped(BaseException):
    pass
def _stop(signum, frame):
    raise _Stopped(signum)
# SIGTERM as an exception that unwinds to an exit, so that the job's finally blocks
# remove its unfinished temporary files (the saves are atomic: no finished-looking
# file is left).  Not SystemExit: crowdnav reports that, raised inside a policy or
# a predictor, as the extension's own call of sys.exit.
signal.signal(signal.SIGTERM, _stop)
# The job and its workers end with the run, even one killed outright (SIGKILL).
from crowdnav.parallel import die_with_parent
die_with_parent({parent}, group=True)
"""

_STOPPED_EXITS = """\
try:
{code}
except _Stopped as stopped:
    sys.exit(128 + stopped.args[0])
"""

_LOWER_PRIORITY = """\
import os
try:  # Linux groups processes by session and shares the processor between the groups
    with open("/proc/self/autogroup", "w") as group:
        group.write("{n}")
except OSError:
    pass
if hasattr(os, "nice"):  # not on Windows
    os.nice({n})
"""


def _start_background(code: str, log_file: Path, fallback: str, niceness: int = 0):
    """Run ``code`` in a Python process of its own session, at ``niceness``, its output
    into ``log_file``.

    The notebooks' kernels run in sessions of their own, and Linux (with
    ``sched_autogroup``) divides the processor between sessions before it
    looks at a process's niceness: so the job gets its own session and sets
    the niceness of that session's group as well as its own (its worker
    processes inherit both).
    """
    log_file.parent.mkdir(parents=True, exist_ok=True)
    out = open(log_file, "w")  # noqa: SIM115 -- closed by _finish_background
    if niceness:
        code = _LOWER_PRIORITY.format(n=int(niceness)) + code
    code = _EXIT_ON_SIGTERM.format(parent=os.getpid()) + _STOPPED_EXITS.format(
        code=textwrap.indent(code, "    "))
    process = subprocess.Popen([sys.executable, "-c", code], stdout=out,
                               stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                               start_new_session=True)
    return process, out, log_file, fallback


def _finish_background(job, log, grace: float = 10.0) -> None:
    """End a background job and every process it started.

    The job leads a session of its own (see :func:`_start_background`), so
    its worker processes (loky's, the authors' loop's) share its process
    group: the whole group is sent SIGTERM, and SIGKILL after ``grace``
    seconds.  Its saves are atomic, so what it had not finished leaves no
    file a later run would take for finished.
    """
    process, out, log_file, fallback = job
    if process.poll() is None:
        # The notebook that needed it has loaded its results, so it finished; or
        # the run stopped early.
        _signal_group(process, signal.SIGTERM)
        try:
            process.wait(timeout=grace)
        except subprocess.TimeoutExpired:
            _signal_group(process, getattr(signal, "SIGKILL", signal.SIGTERM))
            process.wait()
    # Workers outlive a leader that ended first: end them too.
    _signal_group(process, getattr(signal, "SIGKILL", signal.SIGTERM))
    out.close()
    if process.returncode not in (0, -signal.SIGTERM, 128 + signal.SIGTERM):
        log(f"a background job failed (exit {process.returncode}; see {log_file}); "
            f"{fallback}")


def _signal_group(process, signum) -> None:
    """Send ``signum`` to ``process``'s process group (where there are groups),
    else to the process."""
    if hasattr(os, "killpg"):
        try:
            os.killpg(process.pid, signum)
        except (ProcessLookupError, PermissionError):
            pass  # the group is gone
        return
    if process.poll() is None:  # pragma: no cover - not POSIX
        process.terminate()


def stop_kernels() -> None:
    """End at once (SIGKILL) the Jupyter kernels this process started, with their workers.

    Called when a run is stopped (Ctrl-C, SIGTERM) before the exception unwinds
    through papermill: its graceful shutdown asks a kernel that is still running
    a cell to close its sockets, and the kernel then prints ZMQ's traceback after
    the one line that says the run stopped.  The kernel's saves are atomic, so
    killing it leaves no file a later run would take for finished.  Linux only
    (it finds the kernels in ``/proc``); elsewhere papermill's shutdown is left to
    do the work.
    """
    me = os.getpid()
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            parent = int(stat.read_text().rsplit(") ", 1)[1].split()[1])
            if parent != me or b"ipykernel" not in (stat.parent / "cmdline").read_bytes():
                continue
            # jupyter_client starts each kernel in a session of its own: its group
            # holds the kernel and the workers it started (loky's, joblib's).
            os.killpg(int(stat.parent.name), signal.SIGKILL)
        except (OSError, ValueError, IndexError):
            continue  # gone meanwhile, or not ours to signal


def _local_kernels(folder: str):
    """Kernel configuration: talk to the kernels over Unix sockets in ``folder``.

    The kernels run on this machine, so TCP (the default) is not needed, and
    ipykernel warns on every start that TCP without encryption can be
    eavesdropped.
    """
    from traitlets.config import Config

    return Config({"KernelManager": {"transport": "ipc", "ip": os.path.join(folder, "kernel")}})


def _run_all(todo, values, output_dir: Path, html_dir: Path, config, log) -> list[Result]:
    import papermill
    from papermill.exceptions import PapermillExecutionError

    results = []
    for notebook in todo:
        declared = _declared_parameters(notebook)
        output = output_dir / notebook.name
        log(f"running {notebook.name} ...")
        start = time.perf_counter()
        try:
            papermill.execute_notebook(
                str(notebook),
                str(output),
                parameters={k: v for k, v in values.items() if k in declared},
                kernel_name="python3",
                cwd=str(notebook.parent),
                progress_bar=sys.stderr.isatty(),
                config=config,
            )
        except PapermillExecutionError as err:
            raise _failure(notebook, output, err) from None
        seconds = time.perf_counter() - start
        html = write_html(output, html_dir / f"{notebook.stem}.html")
        results.append(Result(notebook, output, seconds, html))
        log(f"  wrote {output} ({seconds:.0f} s) and {html}")
    return results


def write_html(notebook: os.PathLike | str, target: os.PathLike | str) -> Path:
    """Write an executed notebook as one self-contained HTML page.

    Figures are embedded (base64), and so are the ``to_jshtml`` animations,
    so the page opens in any browser without Jupyter or the figures folder.
    """
    import logging

    import nbconvert
    import nbformat

    # nbconvert warns of every figure without alternative text (it gives
    # them a generic one), once per notebook: noise in a run's log.
    quiet = logging.getLogger("crowdnav.reproduce.html")
    quiet.setLevel(logging.ERROR)
    target = Path(target)
    nb = nbformat.read(notebook, as_version=4)
    body, _ = nbconvert.HTMLExporter(log=quiet).from_notebook_node(nb)
    return write_text(target, body)


def plural(n: int, one: str, many: str) -> str:
    """``"1 notebook"``, ``"2 notebooks"``."""
    return f"{n} {one if n == 1 else many}"
