"""``models/``: the trained weights that reproduction loads, and their MANIFEST.

Training (``crowdnav train``) and reproduction are separate jobs.  Training
runs to a stated stopping rule and writes, for each model, its weights, its
training log and an entry of ``models/MANIFEST`` (JSON): the file's sha256
and size, the command, seed and settings that made it, the data digest and
the crowdnav commit, the wall-clock and processor time, where and why it
stopped, its validation numbers, and a small *check* -- outputs on a fixed
sample that :func:`verify` recomputes, so a code change that silently alters
a model fails a test.  Reproduction loads the weights only after
:func:`verify_file` has matched their sha256.
"""

from __future__ import annotations

import contextlib
import fcntl
import hashlib
import json
import platform
import subprocess
from pathlib import Path

from crowdnav import cache

__all__ = ["ModelFileError", "current_commit", "default_models_dir", "entry", "file_digest",
           "read_manifest", "record", "text_digest", "verify_file"]

MANIFEST = "MANIFEST"


class ModelFileError(ValueError):
    """A pinned model file that is missing, changed or of another format."""


def default_models_dir() -> Path:
    """``models/`` beside the ``crowdnav`` package: the checkout's pinned models."""
    return Path(__file__).resolve().parents[2] / "models"


def file_digest(path) -> str:
    """sha256 of a file, in hex."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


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
        cache.write_text(path, json.dumps({"models": dict(sorted(models.items()))}, indent=1,
                                       sort_keys=True) + "\n")
    return path


@contextlib.contextmanager
def _locked(handle):
    fcntl.flock(handle, fcntl.LOCK_EX)
    try:
        yield
    finally:
        fcntl.flock(handle, fcntl.LOCK_UN)


_LOADED_COMMIT: list = []


def current_commit() -> str:
    """The crowdnav commit of the code this process runs: the checkout's commit
    (``+dirty`` for uncommitted changes under ``crowdnav/``) when it was first
    asked, so every seed a process trains names the code it loaded, even if the
    checkout moves on meanwhile."""
    if not _LOADED_COMMIT:
        _LOADED_COMMIT.append(_checkout_commit())
    return _LOADED_COMMIT[0]


def _checkout_commit() -> str:
    root = Path(__file__).resolve().parents[2]
    try:
        head = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], check=True,
                              capture_output=True, text=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--",
                                "crowdnav"], check=True, capture_output=True,
                               text=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
    return head + ("+dirty" if dirty else "")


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
          check: dict, log: str | None = None, commit: str | None = None, **extra) -> dict:
    """A MANIFEST entry for the weights at ``path`` (see the module docstring)."""
    path = Path(path)
    return {"file": path.name, "sha256": file_digest(path), "bytes": path.stat().st_size,
            "command": command, "seed": int(seed), "data_digest": data_digest,
            "crowdnav_commit": commit or current_commit(), "settings": settings,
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
    path = folder / models[name]["file"]
    if not path.exists():
        raise ModelFileError(f"{path}: missing (listed in {folder / MANIFEST}); restore it "
                             "with git or run `crowdnav reproduce --retrain`")
    digest = file_digest(path)
    if digest != models[name]["sha256"]:
        raise ModelFileError(f"{path}: sha256 {digest[:12]}... differs from the MANIFEST's "
                             f"{models[name]['sha256'][:12]}...; restore it with git or run "
                             "`crowdnav reproduce --retrain`")
    return path
