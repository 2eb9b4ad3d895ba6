"""``models/``: the trained weights that reproduction loads, and their MANIFEST.

Training (``crowdnav train``) and reproduction are separate jobs.  Training
runs to a stated stopping rule and writes, for each model, its weights, its
training log and an entry of ``models/MANIFEST`` (JSON): the file's sha256
and size, the command, seed and settings that made it, the data digest and
the crowdnav commit, the wall-clock and processor time, where and why it
stopped, its validation numbers, and a small *check* -- outputs on a fixed
sample that :func:`verify` recomputes, so a code change that silently alters
a model fails a test.  Reproduction loads the weights only after
:func:`verify_file` has matched their sha256, and checks the whole pinned set
first (:func:`verify_all`): every weights file and every log present and of
its sha256, and every entry's stopping point the one its log shows.

Format 2 of the MANIFEST (:data:`FORMAT`, kept at its top level) adds to every
entry ``log_sha256`` and ``log_bytes`` (the training log's digest and size)
and ``commits`` (every crowdnav commit the model was trained under, oldest
first; ``crowdnav_commit`` stays, the commit of the last session).  Entries
of format 1 stay readable; :func:`upgrade` brings a MANIFEST to format 2.
Weights are written in :func:`crowdnav.cache.save_torch`'s format (tensors and
JSON, read with ``weights_only=True``); :func:`upgrade` re-saves older files
with the same tensors, once their sha256 has matched the MANIFEST.
"""

from __future__ import annotations

import contextlib
import fcntl
import hashlib
import json
import os
import platform
from pathlib import Path

import pandas as pd

from crowdnav import cache, data

__all__ = ["FORMAT", "ModelFileError", "check_log", "current_commit", "default_models_dir",
           "entry", "file_digest", "install", "log_stop", "merge", "pin", "read_manifest", "record",
           "text_digest", "trained_dir", "upgrade", "verify_all", "verify_file"]

MANIFEST = "MANIFEST"
FORMAT = 2
"""The MANIFEST's format (see the module docstring)."""
PENDING = ".new"
"""Suffix of a file :func:`install` has written but not yet renamed into place."""


class ModelFileError(ValueError):
    """A pinned model file that is missing, changed or of another format."""


def default_models_dir() -> Path:
    """``models/`` beside the ``crowdnav`` package: the checkout's pinned models."""
    return Path(__file__).resolve().parents[2] / "models"


def trained_dir() -> Path:
    """Where ``crowdnav train`` writes by default: ``trained/`` in the model cache
    (:func:`crowdnav.data.models_dir`), never the checkout's ``models/``."""
    return data.models_dir() / "trained"


file_digest = cache.file_sha256
"""sha256 of a file, in hex (:func:`crowdnav.cache.file_sha256`)."""


def text_digest(text: str) -> str:
    """sha256 of a string (UTF-8), in hex: the key of a training's checkpoint."""
    return hashlib.sha256(text.encode()).hexdigest()


def read_manifest(models_dir=None) -> dict:
    """``{name: entry}`` of ``models_dir``'s MANIFEST (empty when there is none)."""
    path = Path(models_dir or default_models_dir()) / MANIFEST
    if not path.exists():
        return {}
    try:
        manifest = json.loads(path.read_text())
    except json.JSONDecodeError as err:
        raise ModelFileError(f"{path}: not valid JSON ({err})") from None
    if not isinstance(manifest, dict) or not isinstance(manifest.get("models"), dict):
        raise ModelFileError(f"{path}: expected an object with a 'models' object")
    return manifest["models"]


def record(name: str, item: dict, models_dir=None) -> Path:
    """Add or replace the entry ``name`` of the MANIFEST (atomically)."""
    folder = Path(models_dir or default_models_dir())
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / MANIFEST
    # Seeds and protocols train in processes of their own: one writer at a time.
    with open(folder / ".MANIFEST.lock", "w") as lock, _locked(lock):
        models = read_manifest(folder)
        models[name] = item
        _write(folder, models)
    return path


def _write(folder: Path, models: dict) -> None:
    cache.write_text(folder / MANIFEST, json.dumps(
        {"format": FORMAT, "models": dict(sorted(models.items()))}, indent=1,
        sort_keys=True) + "\n")


@contextlib.contextmanager
def _locked(handle):
    fcntl.flock(handle, fcntl.LOCK_EX)
    try:
        yield
    finally:
        fcntl.flock(handle, fcntl.LOCK_UN)


def current_commit() -> str:
    """The crowdnav commit of the code this process runs
    (:func:`crowdnav.cache.code_commit`)."""
    return cache.code_commit()


def _processor() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def entry(path, *, command: str, seed: int, data_digest: str, settings: dict,
          wall_seconds: float, processor_seconds: float, stopped: dict, validation: dict,
          check: dict, log: str | None = None, commit: str | None = None,
          commits: list | None = None, log_path=None, **extra) -> dict:
    """A MANIFEST entry for the weights at ``path`` (see the module docstring).

    ``commits``: every commit the model was trained under (default: ``commit``);
    ``log_path``: the log file, when it is not yet at ``log``'s name beside the
    weights (its digest is recorded)."""
    path = Path(path)
    commit = commit or current_commit()
    commits = list(commits or [commit])
    log_file = Path(log_path) if log_path is not None else (path.parent / log if log else None)
    logged = ({"log_sha256": file_digest(log_file), "log_bytes": log_file.stat().st_size}
              if log_file is not None and log_file.is_file() else {})
    return {"file": path.name, "sha256": file_digest(path), "bytes": path.stat().st_size,
            "command": command, "seed": int(seed), "data_digest": data_digest,
            "crowdnav_commit": commit, "commits": commits, **logged, "settings": settings,
            "wall_seconds": round(float(wall_seconds), 1),
            "processor_seconds": round(float(processor_seconds), 1),
            "processor": _processor(), "stopped": stopped, "validation": validation,
            "check": check, "log": log, **extra}


def verify_file(name: str, models_dir=None) -> Path:
    """The path of pinned model ``name`` after checking it against the MANIFEST.

    Raises
    ------
    ModelFileError
        When the entry or the file is missing, or its sha256 differs.
    """
    folder = Path(models_dir or default_models_dir())
    models = read_manifest(folder)
    if name not in models:
        raise ModelFileError(f"{folder / MANIFEST}: no entry {name!r}; train it with "
                             "`crowdnav train` or run `crowdnav reproduce --retrain`")
    return _settled(folder, models[name]["file"], models[name]["sha256"])


def _settled(folder: Path, file: str, sha256: str) -> Path:
    """``folder / file``, checked to have ``sha256``.  An :func:`install` cut short
    after its MANIFEST was written leaves the new file under a pending name: it is
    renamed into place here, so the MANIFEST and the files agree again."""
    path = folder / file
    pending = path.with_name(path.name + PENDING)
    if pending.is_file() and file_digest(pending) == sha256:
        try:
            os.replace(pending, path)
        except OSError:
            return pending  # a read-only checkout: the pending file is the listed one
    if not path.exists():
        raise ModelFileError(f"{path}: missing (listed in {folder / MANIFEST}); restore it "
                             "with git or run `crowdnav reproduce --retrain`")
    digest = file_digest(path)
    if digest != sha256:
        raise ModelFileError(f"{path}: sha256 {digest[:12]}... differs from the MANIFEST's "
                             f"{sha256[:12]}...; restore it with git or run "
                             "`crowdnav reproduce --retrain`")
    return path


def log_stop(item: dict, log: pd.DataFrame) -> dict:
    """Where a model stopped, as its training log shows it: ``{"epoch", "best_epoch"}``
    for a network trained in epochs (the best epoch is the lowest validation loss),
    ``{"episodes"}`` for an RL robot (the log's last validation for the model
    trained to its stopping rule; the snapshot's own row for the paper's budget), and
    for a run that kept its best checkpoint ``{"stopped at episodes"}`` the log's last
    validation and ``{"episodes"}`` the kept one's, a row of the log."""
    if "epoch" in item["stopped"]:
        losses = log["validation loss"].to_numpy()
        return {"epoch": int(log["epoch"].max()),
                "best_epoch": int(log["epoch"].iloc[int(pd.Series(losses).idxmin())])}
    episodes = int(item["stopped"]["episodes"])
    kept = episodes if (log["episodes"] == episodes).any() else None
    if item["stopped"].get("reason") == "the paper's budget":
        return {"episodes": kept}
    if "stopped at episodes" in item["stopped"]:
        # The paired rule keeps its best checkpoint: the run stopped at the log's last
        # validation, and the weights kept are one of the log's rows.
        return {"stopped at episodes": int(log["episodes"].iloc[-1]), "episodes": kept}
    return {"episodes": int(log["episodes"].iloc[-1])}


def check_log(name: str, item: dict, folder) -> pd.DataFrame | None:
    """The training log of entry ``name``, checked to agree with the entry: where
    it stopped (:func:`log_stop`) and its validation numbers.  None for an entry
    without a log.

    Raises
    ------
    ModelFileError
        One line naming the MANIFEST entry, the log and the first disagreement.
    """
    if not item.get("log"):
        return None
    path = Path(folder) / item["log"]
    log = pd.read_csv(path)
    stopped = item["stopped"]
    shown = log_stop(item, log)
    for key, value in shown.items():
        if stopped.get(key) != value:
            raise ModelFileError(f"{Path(folder) / MANIFEST}: {name}'s stopped.{key} is "
                                 f"{stopped.get(key)!r}, its log {path} shows {value!r}")
    if "epoch" in stopped:
        row = log[log["epoch"] == stopped["best_epoch"]].iloc[-1]
        numbers = {"loss": row["validation loss"]}
    else:
        row = log[log["episodes"] == stopped["episodes"]].iloc[-1]
        numbers = {k: row[k] for k in item.get("validation", {}) if k in row.index}
    for key, value in numbers.items():
        recorded = item["validation"].get(key)
        if not (isinstance(recorded, (int, float)) and abs(float(value) - recorded)
                <= 1e-9 * max(1.0, abs(recorded))):
            raise ModelFileError(f"{Path(folder) / MANIFEST}: {name}'s validation {key} is "
                                 f"{recorded!r}, its log {path} shows {float(value)!r}")
    return log


def verify_all(models_dir=None, names=None) -> dict:
    """Check the whole pinned set (or the entries ``names``) before a run: every
    weights file and every log the MANIFEST lists present and of its sha256, and
    every entry's stopping point and validation numbers those of its log
    (:func:`check_log`).

    Returns
    -------
    dict
        ``{name: training log}`` (None for an entry without one).

    Raises
    ------
    ModelFileError
        One line naming the first file or entry that fails.
    """
    folder = Path(models_dir or default_models_dir())
    models = read_manifest(folder)
    logs = {}
    for name in sorted(models if names is None else names):
        if name not in models:
            raise ModelFileError(f"{folder / MANIFEST}: no entry {name!r}")
        item = models[name]
        _settled(folder, item["file"], item["sha256"])
        if item.get("log"):
            if "log_sha256" not in item:
                raise ModelFileError(f"{folder / MANIFEST}: {name}'s log {item['log']} has no "
                                     "sha256 (a MANIFEST of format 1): run "
                                     "`python scripts/upgrade_manifest.py`")
            _settled(folder, item["log"], item["log_sha256"])
        logs[name] = check_log(name, item, folder)
    return logs


def _state(item: dict | None) -> str:
    if item is None:
        return "none"
    stopped = item["stopped"]
    where = (f"epoch {stopped['best_epoch']} of {stopped['epoch']}" if "epoch" in stopped
             else f"{stopped['episodes']} episodes")
    how = "converged" if stopped.get("converged") else f"not converged ({stopped['reason']})"
    return f"{how}, {where}"


def install(items: dict, files: dict, models_dir=None, force: bool = False) -> Path:
    """Write models and their MANIFEST entries into ``models_dir`` as one step.

    The files are first copied in under pending names (``NAME.new``), then the
    MANIFEST is written (atomically), then the pending files are renamed into
    place.  An interrupt before the MANIFEST leaves the old pair; one after it
    leaves the new MANIFEST and the new files under their pending names, which
    :func:`verify_file` renames into place.  Never a MANIFEST that names weights
    it does not hold.

    Parameters
    ----------
    items : dict
        ``{name: entry}`` (:func:`entry`; their sha256 are those of ``files``).
    files : dict
        ``{file name in models_dir: path of its content}``: weights and logs.
    force : bool
        Replace a converged model with one that is not converged.  Without it,
        that is refused, before anything is written.

    Raises
    ------
    ModelFileError
        A converged model would be replaced by one that is not; the message
        says what would be lost.
    """
    folder = Path(models_dir or default_models_dir())
    folder.mkdir(parents=True, exist_ok=True)
    with open(folder / ".MANIFEST.lock", "w") as lock, _locked(lock):
        models = read_manifest(folder)
        for name, item in items.items():
            old = models.get(name)
            if (not force and old is not None and old["stopped"].get("converged")
                    and not item["stopped"].get("converged")):
                raise ModelFileError(
                    f"{folder / old['file']} is {_state(old)}; the new {name} is "
                    f"{_state(item)}: replacing it would lose that training, so nothing was "
                    "written; the same command with --force replaces it (training resumes "
                    "from its checkpoint)")
        pending = {}
        for file, source in files.items():
            target = folder / (file + PENDING)
            if Path(source).resolve() != target.resolve():
                cache.write_bytes(target, Path(source).read_bytes())
            pending[file] = target
        models.update(items)
        _write(folder, models)
        for file, target in pending.items():
            os.replace(target, folder / file)
    return folder / MANIFEST


def pin(names, source, models_dir=None, force: bool = False) -> Path:
    """Copy the trained models ``names`` (their weights, logs and entries) from the
    folder ``source`` (by default ``crowdnav train`` writes into
    :func:`trained_dir`) into ``models_dir`` (default the checkout's ``models/``),
    each file checked against its sha256 first, as one step (:func:`install`)."""
    source = Path(source)
    entries = read_manifest(source)
    items, files = {}, {}
    for name in names:
        if name not in entries:
            raise ModelFileError(f"{source / MANIFEST}: no entry {name!r} to pin")
        item = entries[name]
        files[item["file"]] = _settled(source, item["file"], item["sha256"])
        if item.get("log"):
            files[item["log"]] = _settled(source, item["log"], item["log_sha256"])
        items[name] = item
    return install(items, files, models_dir, force=force)


def merge(other, models_dir=None) -> list:
    """Take into ``models_dir``'s MANIFEST the entries of another MANIFEST ``other``
    (a path, or its ``{name: entry}``) that it lacks or that describe other weights
    (another branch trained them again), leaving those it holds re-saved
    (``resaved_from`` names the other's sha256).  Then :func:`upgrade` the result;
    the files themselves must already be in ``models_dir`` (a ``git merge`` brings
    them).

    Returns
    -------
    list of str
        One line per entry taken.
    """
    folder = Path(models_dir or default_models_dir())
    if not isinstance(other, dict):
        path = Path(other)
        try:
            other = json.loads(path.read_text())["models"]
        except (OSError, ValueError, KeyError, TypeError) as err:
            raise ModelFileError(f"{path}: not a MANIFEST ({err})") from None
    taken = []
    with open(folder / ".MANIFEST.lock", "w") as lock, _locked(lock):
        models = read_manifest(folder)
        for name, item in sorted(other.items()):
            ours = models.get(name)
            if ours is not None and item["sha256"] in (ours["sha256"],
                                                       *ours.get("resaved_from", [])):
                continue
            models[name] = item
            taken.append(f"{name}: taken ({item['file']}, sha256 {item['sha256'][:12]}...)")
        if taken:
            _write(folder, models)
    return taken


def upgrade(models_dir=None) -> list:
    """Bring a MANIFEST and its files to :data:`FORMAT`, and check them; idempotent.

    For every entry: the weights are checked against their sha256 first; weights
    in an older file format are then re-saved in
    :func:`crowdnav.cache.save_torch`'s (the same tensors, checked after the
    write), their new sha256 and size recorded and the old sha256 kept in
    ``resaved_from``; the log gets ``log_sha256`` and ``log_bytes``; ``commits``
    is filled from ``crowdnav_commit``; and the entry is checked against its log
    (:func:`check_log`).  Run it after adding models trained by older code (or
    after a merge that adds MANIFEST entries): a second run changes nothing.

    Returns
    -------
    list of str
        One line per change made (empty when there was nothing to do).

    Raises
    ------
    ModelFileError
        A file missing or not of its recorded sha256, or an entry its log
        contradicts: nothing is changed then.
    """
    folder = Path(models_dir or default_models_dir())
    path = folder / MANIFEST
    with open(folder / ".MANIFEST.lock", "w") as lock, _locked(lock):
        models = read_manifest(folder)
        fmt = json.loads(path.read_text()).get("format", 1) if path.exists() else FORMAT
        changes, files = [], {}
        for name in sorted(models):
            item = dict(models[name])
            weights = _settled(folder, item["file"], item["sha256"])
            if weights.suffix == ".pt" and not _is_bundle(weights):
                new = folder / (item["file"] + PENDING)
                _resave(weights, new)
                item["resaved_from"] = [*item.get("resaved_from", []), item["sha256"]]
                item["sha256"], item["bytes"] = file_digest(new), new.stat().st_size
                files[item["file"]] = new
                changes.append(f"{name}: {item['file']} re-saved as tensors and JSON "
                               f"(sha256 {item['sha256'][:12]}...)")
            if item.get("log"):
                log = folder / item["log"]
                if "log_sha256" in item:
                    _settled(folder, item["log"], item["log_sha256"])
                else:
                    if not log.is_file():
                        raise ModelFileError(f"{log}: missing (the log of {name} in {path})")
                    item["log_sha256"], item["log_bytes"] = file_digest(log), log.stat().st_size
                    changes.append(f"{name}: sha256 of its log {item['log']} recorded")
            if not item.get("commits"):
                item["commits"] = [item.get("crowdnav_commit", "unknown")]
                changes.append(f"{name}: commits {item['commits']}")
            check_log(name, item, folder)
            models[name] = item
        if changes or fmt != FORMAT:
            _write(folder, models)
            for file, new in files.items():
                os.replace(new, folder / file)
            changes.append(f"{path}: format {FORMAT}")
    return changes


def _is_bundle(path: Path) -> bool:
    return cache.is_bundle(path)


def _resave(path: Path, new: Path) -> None:
    """Re-save the pinned weights at ``path`` (already matched to the MANIFEST's sha256,
    so they are the checkout's own) in :func:`crowdnav.cache.save_torch`'s format."""
    import torch  # heavy: only the models need it

    # Their sha256 is the MANIFEST's, committed with the checkout: this one full
    # unpickling reads files the project wrote, never one from elsewhere.
    saved = torch.load(path, weights_only=False, map_location="cpu")
    cache.save_torch(saved, new)
    again = cache.load_torch(new)
    if not _same(saved, again):
        new.unlink()
        raise ModelFileError(f"{path}: re-saved weights differ from the original; not replaced")


def _same(a, b) -> bool:
    import torch  # heavy: only the models need it

    if isinstance(a, torch.Tensor):
        return isinstance(b, torch.Tensor) and a.dtype == b.dtype and torch.equal(a, b)
    if isinstance(a, dict):
        return isinstance(b, dict) and list(a) == list(b) and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, (list, tuple)):
        return isinstance(b, list) and len(a) == len(b) and all(map(_same, a, b))
    return a == b or (a != a and b != b)  # NaN equals NaN here
