"""Atomic writes and self-healing loads for every file crowdnav saves.

A save that is interrupted (Ctrl-C, SIGTERM, a full disk) must never leave
a half-written file where a later run would take it for finished: every
writer here writes a temporary file in the target's own folder (so the
rename stays on one file system) and renames it over the target only once
the bytes are complete.  A reader that meets a corrupt entry anyway (a file
copied in by hand, a disk error) rebuilds it with one warning line naming
the file, instead of failing on every later run.

Nothing read from a file runs code.  Weights and checkpoints are tensors and
JSON (:func:`save_torch`), read with ``torch.load(..., weights_only=True)``
and checked against the digest saved with them.  Pickles (the saved records)
and joblib files (the forests) run code as they load, so they are read only
when their SHA-256 is one this machine wrote (:func:`vouch`, recorded in the
cache's ``trusted/`` folder), one ``models/MANIFEST`` lists, or one the user
trusted (``--trust-model``, :func:`trust_file`); any other is refused unread
and, in the cache, rebuilt.  The record guards against files from elsewhere
(sent, downloaded, copied in), not against someone who can already write into
this machine's cache.
"""

from __future__ import annotations

import contextlib
import errno
import hashlib
import json
import os
import pickle
import re
import stat
import subprocess
import tempfile
import warnings
from pathlib import Path

import joblib
import numpy as np
import pooch

from crowdnav.data.home import cache_dir

__all__ = ["CacheWarning", "CorruptEntry", "OutputRefused", "UntrustedFile", "atomic_write",
           "cached", "check_metadata", "check_target", "check_writable_dir",
           "check_writable_file", "checkpoint_commits", "code_commit", "file_sha256", "is_bundle",
           "is_trusted", "load_checkpoint", "load_joblib", "load_model", "load_or_rebuild",
           "load_pickle", "load_torch", "lock", "save_checkpoint", "save_model", "save_npz",
           "save_pickle", "save_torch", "source_digest", "trust_file", "vouch", "write_bytes",
           "write_text"]

_PICKLE_MAGIC = b"crowdnav pickle sha256 "


class CacheWarning(UserWarning):
    """A cache entry could not be read and is being rebuilt."""


class CorruptEntry(Exception):
    """A cache entry's bytes do not match their digest.  Not a ValueError (which
    :func:`load_or_rebuild` takes for "stale"), so it is rebuilt with a warning."""


class UntrustedFile(CorruptEntry):
    """A file whose loading could run code (a pickle, a joblib file), and which
    neither this machine wrote nor ``models/MANIFEST`` lists: it is not loaded.
    In the cache it is rebuilt with one warning, like a corrupt entry."""


class OutputRefused(OSError, ValueError):
    """A file or folder crowdnav will not write, or could not write: one line
    naming it.  An ``OSError`` (callers that skip an unwritable cache still do)
    and a ``ValueError`` (the command line reports it as one line)."""


_WRITE_ERRNOS = frozenset(getattr(errno, name) for name in
                          ("ENOSPC", "EDQUOT", "EFBIG", "EROFS", "EIO")
                          if hasattr(errno, name))
"""Failures of writing a file itself (a full disk, a read-only file system), as
opposed to failures of whatever the writer was reading."""


def _kind(path: Path, mode: int) -> str:
    """What a path that is not a regular file is, in words."""
    if stat.S_ISLNK(mode):
        try:
            if path.exists():
                return f"a symbolic link (to {os.readlink(path)})"
        except OSError:
            pass
        return "a symbolic link that leads nowhere (dangling, or a loop)"
    kinds = ((stat.S_ISDIR, "a folder"), (stat.S_ISFIFO, "a named pipe (FIFO)"),
             (stat.S_ISCHR, "a device"), (stat.S_ISBLK, "a device"),
             (stat.S_ISSOCK, "a socket"))
    return next((word for test, word in kinds if test(mode)), "not a regular file")


def check_target(path: os.PathLike | str, what: str = "the output") -> Path:
    """Refuse to write over ``path`` when it exists and is not a regular file.

    A rename goes over whatever the name holds: a named pipe a reader waits
    on, a device node (``/dev/full``, as root), a symbolic link (the link is
    replaced, not what it points to).  crowdnav writes only regular files,
    so anything else under the name is left alone and named instead.

    Raises
    ------
    OutputRefused
        One line naming ``what``, ``path`` and what it is.
    """
    path = Path(path)
    try:
        mode = os.lstat(path).st_mode
    except FileNotFoundError:
        return path
    except OSError as err:  # a parent that is a file, or a loop
        raise OutputRefused(f"{what} {path}: {err.strerror}") from None
    if not stat.S_ISREG(mode):
        raise OutputRefused(f"{what} {path} is {_kind(path, mode)}, not a regular file; "
                            "crowdnav writes only regular files: remove it or name another")
    return path


@contextlib.contextmanager
def atomic_write(path: os.PathLike | str, suffix: str = ""):
    """A temporary path beside ``path``, renamed over it when the block ends cleanly.

    Parameters
    ----------
    path : path-like
        The final file.  Its folder is created.
    suffix : str
        Given to the temporary name, for writers that insist on an extension
        (``np.savez`` appends ``.npz`` to any name that lacks it).

    Yields
    ------
    pathlib.Path
        Write the whole file there.  On an exception (KeyboardInterrupt
        included) it is deleted and ``path`` is left as it was.

    Raises
    ------
    OutputRefused
        Before anything is written, when ``path`` exists and is not a regular
        file (:func:`check_target`) or its folder cannot be made; after, when
        the bytes could not be written (a full disk, a read-only file system),
        naming ``path``.
    """
    path = Path(path)
    _nearest_folder(path.parent, "the output", path)
    check_target(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.",
                                   suffix=".tmp" + suffix)
    except OSError as err:
        raise OutputRefused(f"cannot write {path}: {err.strerror}") from None
    os.close(fd)
    tmp = Path(tmp)
    try:
        try:
            yield tmp
            # mkstemp makes the file private (0600); the target gets the mode any
            # ordinary write would have given it.
            with contextlib.suppress(OSError):
                os.chmod(tmp, 0o666 & ~_umask())
            check_target(path)  # again: something may have taken the name meanwhile
            os.replace(tmp, path)
        except OutputRefused:
            raise
        except OSError as err:
            if err.errno not in _WRITE_ERRNOS:
                raise
            raise OutputRefused(f"could not write {path}: {err.strerror}") from None
    finally:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def write_bytes(path: os.PathLike | str, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically."""
    with atomic_write(path) as tmp:
        tmp.write_bytes(data)
    return Path(path)


def write_text(path: os.PathLike | str, text: str, encoding: str = "utf-8") -> Path:
    """Write ``text`` to ``path`` atomically."""
    return write_bytes(path, text.encode(encoding))


def save_npz(path: os.PathLike | str, **arrays) -> Path:
    """``np.savez`` of ``arrays`` into ``path``, atomically."""
    with atomic_write(path, suffix=".npz") as tmp:
        np.savez(tmp, **arrays)
    return Path(path)


def save_pickle(obj, path: os.PathLike | str) -> Path:
    """Pickle ``obj`` into ``path`` atomically, behind the SHA-256 of its bytes.

    A pickle has no checksum of its own: a flipped byte can load as another
    number without a word.  :func:`load_pickle` checks the digest first.
    """
    payload = pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL)
    digest = hashlib.sha256(payload).hexdigest()
    vouch(digest)
    return write_bytes(path, _PICKLE_MAGIC + digest.encode() + b"\n" + payload)


def load_pickle(path: os.PathLike | str):
    """What :func:`save_pickle` wrote.

    Raises
    ------
    ValueError
        When the file is not one :func:`save_pickle` wrote (an older format).
    CorruptEntry
        When its bytes no longer match their digest (truncated, altered).
    UntrustedFile
        When its digest is not one this machine wrote (:func:`vouch`): a pickle
        runs code as it loads, so a file copied in from elsewhere is never read.
    """
    data = Path(path).read_bytes()
    head, _, payload = data.partition(b"\n")
    if not head.startswith(_PICKLE_MAGIC):
        raise ValueError(f"{path}: not a crowdnav pickle (an older cache format?)")
    digest = hashlib.sha256(payload).hexdigest()
    if digest.encode() != head[len(_PICKLE_MAGIC):]:
        raise CorruptEntry("the bytes do not match their digest (truncated or altered)")
    if not is_trusted(digest):
        raise UntrustedFile(f"{_NOT_OURS}; not unpickled")
    return pickle.loads(payload)


_BUNDLE = "crowdnav tensors and JSON, v1"
"""The ``format`` of a file :func:`save_torch` writes."""

_NOT_OURS = ("its digest is neither one crowdnav wrote on this machine nor one models/MANIFEST "
             "lists")


def save_torch(obj, path: os.PathLike | str) -> Path:
    """Save ``obj`` (dicts, lists, tensors, numpy arrays and plain values) into
    ``path``, atomically, as a file ``torch.load(..., weights_only=True)`` reads.

    Everything but the tensors is written as one JSON text beside them, and a
    SHA-256 of the JSON and of every tensor's bytes goes in too: a file from
    elsewhere can then be read without running any of its code (a pickled
    object would run as it loads), and a flipped byte anywhere in the weights
    is caught on load (:func:`load_torch`), not trained on or evaluated.
    Tuples come back as lists; ``OrderedDict`` as dict (``load_state_dict``
    takes either).
    """
    import torch  # heavy and optional: only the learned models need it

    tensors: dict = {}
    text = json.dumps(_split(obj, tensors), allow_nan=True)
    bundle = {"format": _BUNDLE, "json": text, "tensors": tensors,
              "sha256": _bundle_digest(text, tensors)}
    with atomic_write(path) as tmp:
        torch.save(bundle, tmp)
    return Path(path)


def _split(value, tensors: dict):
    """``value`` as JSON, its tensors and arrays moved into ``tensors``."""
    import torch  # heavy and optional: only the learned models need it

    if isinstance(value, torch.Tensor):
        name = str(len(tensors))
        tensors[name] = value.detach().cpu().clone()
        return {"__tensor__": name}
    if isinstance(value, np.ndarray):
        name = str(len(tensors))
        tensors[name] = torch.from_numpy(np.array(value, copy=True))
        return {"__array__": name}
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, dict):
        if all(isinstance(k, str) and not k.startswith("__") for k in value):
            return {k: _split(v, tensors) for k, v in value.items()}
        # Integer keys (an optimiser's state) are kept as they were.
        return {"__items__": [[_split(k, tensors), _split(v, tensors)] for k, v in value.items()]}
    if isinstance(value, (list, tuple)):
        return [_split(v, tensors) for v in value]
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    raise TypeError(f"cannot save a {type(value).__name__} as tensors and JSON")


def _join(value, tensors: dict):
    """What :func:`_split` took apart."""
    if isinstance(value, list):
        return [_join(v, tensors) for v in value]
    if not isinstance(value, dict):
        return value
    if set(value) == {"__tensor__"}:
        return tensors[value["__tensor__"]]
    if set(value) == {"__array__"}:
        return tensors[value["__array__"]].numpy()
    if set(value) == {"__items__"}:
        return {_join(k, tensors): _join(v, tensors) for k, v in value["__items__"]}
    return {k: _join(v, tensors) for k, v in value.items()}


def _bundle_digest(text: str, tensors: dict) -> str:
    h = hashlib.sha256(text.encode())
    for name in sorted(tensors, key=int):
        t = tensors[name].contiguous()
        h.update(f"\0{name}\0{t.dtype}\0{tuple(t.shape)}\0".encode())
        h.update(t.numpy().tobytes())
    return h.hexdigest()


def load_torch(path: os.PathLike | str):
    """What :func:`save_torch` wrote, read with ``weights_only=True``: a file that
    holds any other Python object is refused before anything in it runs.

    A file of tensors and plain values written otherwise (``torch.save`` of a
    state dict) is returned as it is, without a digest to check.

    Raises
    ------
    UntrustedFile
        When the file holds Python objects that only a full unpickling reads.
    CorruptEntry
        When the bytes no longer match the digest saved with them.
    """
    import torch  # heavy and optional: only the learned models need it

    try:
        saved = torch.load(path, weights_only=True, map_location="cpu")
    except pickle.UnpicklingError as err:
        found = re.search(r"GLOBAL (\S+)", str(err))
        what = found.group(1) if found else "an object torch will not read safely"
        raise UntrustedFile(f"holds Python objects besides tensors and plain values ({what}): "
                            "not loaded, as loading them could run code") from None
    if not (isinstance(saved, dict) and saved.get("format") == _BUNDLE):
        return saved
    text, tensors = saved.get("json"), saved.get("tensors")
    if not isinstance(text, str) or not isinstance(tensors, dict) or \
            saved.get("sha256") != _bundle_digest(text, tensors):
        raise CorruptEntry("the weights do not match their digest (altered or damaged)")
    return _join(json.loads(text), tensors)


def is_bundle(path: os.PathLike | str) -> bool:
    """Whether ``path`` is a file :func:`save_torch` wrote (read without running code)."""
    import torch  # heavy and optional: only the learned models need it

    try:
        saved = torch.load(path, weights_only=True, map_location="cpu")
    except Exception:  # noqa: BLE001 - whatever it is, it is not one
        return False
    return isinstance(saved, dict) and saved.get("format") == _BUNDLE


def _trust_dir() -> Path:
    return cache_dir() / "trusted"


def _trust_dirs() -> list:
    """This machine's records: the cache's, and the user cache folder's (where a run
    without ``$CROWDNAV_CACHE`` keeps its models)."""
    return [_trust_dir(), Path(pooch.os_cache("crowdnav")) / "trusted"]


_TRUSTED: set = set()
"""Digests trusted in this process only (``--trust-model``)."""


def vouch(digest: str) -> None:
    """Record that this machine wrote a file (or pickle payload) of SHA-256 ``digest``,
    so that :func:`is_trusted` lets it be unpickled later.  The record is an empty
    file named by the digest in the cache's ``trusted/`` folder."""
    folder = _trust_dir()
    try:
        folder.mkdir(parents=True, exist_ok=True)
        (folder / digest).touch()
    except OSError:
        _TRUSTED.add(digest)  # a read-only cache: trusted for this process only


def trust_file(path: os.PathLike | str) -> str:
    """Trust the file at ``path`` for the rest of this process (``--trust-model``);
    its sha256."""
    digest = file_sha256(path)
    _TRUSTED.add(digest)
    return digest


def is_trusted(digest: str) -> bool:
    """Whether a file of SHA-256 ``digest`` may be unpickled: this machine wrote
    it (:func:`vouch`), ``models/`` of the checkout lists it in its MANIFEST, or
    the user trusted it (:func:`trust_file`)."""
    if digest in _TRUSTED or any((d / digest).is_file() for d in _trust_dirs()):
        return True
    listed = Path(__file__).resolve().parents[1] / "models" / "MANIFEST"
    try:
        models = json.loads(listed.read_text()).get("models", {})
    except (OSError, ValueError, AttributeError):
        return False
    return any(isinstance(e, dict) and e.get("sha256") == digest for e in models.values())


def file_sha256(path: os.PathLike | str) -> str:
    """SHA-256 of a file's bytes, in hex, read in blocks of 1 MiB."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def load_joblib(path: os.PathLike | str):
    """``joblib.load(path)``, only for a file :func:`is_trusted` names.

    joblib files are pickles: loading one runs whatever code it holds.  So one
    whose sha256 this machine did not write (:func:`save_model` records it) and
    ``models/MANIFEST`` does not list is refused unread.

    Raises
    ------
    UntrustedFile
        One line naming the file, and ``--trust-model``.
    """
    digest = file_sha256(path)
    if not is_trusted(digest):
        raise UntrustedFile(f"sha256 {digest[:12]}...: {_NOT_OURS}; a joblib file can run code "
                            "as it loads, so it is not loaded (--trust-model if you trust it)")
    return joblib.load(path)


def save_model(path: os.PathLike | str, metadata: dict, dump, **payload) -> Path:
    """``dump({"metadata": metadata, **payload}, tmp)`` into a file beside ``path``,
    renamed over it: a model is saved whole with the metadata it was trained with,
    or not at all.

    Parameters
    ----------
    path : path-like
    metadata : dict
        What :func:`load_model` compares a later run's wishes with.
    dump : callable
        ``dump(obj, file)``: ``torch.save`` (which stands for :func:`save_torch`:
        tensors and JSON, read back with ``weights_only=True``), or
        ``joblib.dump`` with its options (the file's sha256 is then recorded as
        one this machine wrote, :func:`vouch`, which :func:`load_joblib` asks for).
    **payload
        The model's own entries (``state_dict=...``, ``model=...``), saved after
        the metadata in this order.
    """
    path = Path(path)
    obj = {"metadata": metadata, **payload}
    if getattr(dump, "__module__", "").startswith("torch") or dump is save_torch:
        return save_torch(obj, path)
    with atomic_write(path, suffix=path.suffix) as tmp:
        dump(obj, tmp)
        digest = file_sha256(tmp)
    vouch(digest)
    return path


def check_metadata(path: os.PathLike | str, metadata: dict, expect: dict | None) -> None:
    """Raise ``ValueError`` naming ``path`` and the first item of ``expect`` that
    ``metadata`` records otherwise (the entry is stale: retrained, not reused)."""
    for key, value in (expect or {}).items():
        # As saved: tuples come back as lists (:func:`save_torch`).
        if _plain(metadata.get(key)) != _plain(value):
            raise ValueError(f"{path}: {key} is {metadata.get(key)!r}, expected {value!r}")


def _plain(value):
    try:
        return json.loads(json.dumps(value))
    except (TypeError, ValueError):
        return value


def load_model(path: os.PathLike | str, read, expect: dict | None = None) -> tuple[dict, dict]:
    """A model :func:`save_model` wrote, and its metadata, checked against ``expect``.

    Parameters
    ----------
    path : path-like
    read : callable
        ``read(path)``: :func:`load_torch` or :func:`load_joblib` (``joblib.load``
        stands for :func:`load_joblib`: an untrusted file is refused unread).
    expect : dict, optional
        Metadata the model must carry (:func:`check_metadata`).

    Returns
    -------
    saved : dict
        Everything that was saved (``{}`` for a file of another layout).
    metadata : dict
    """
    if getattr(read, "__module__", "").startswith("joblib"):
        read = load_joblib
    saved = read(path)
    if not isinstance(saved, dict):
        saved = {}
    metadata = saved.get("metadata", {})
    check_metadata(path, metadata, expect)
    return saved, metadata


def cached(path: os.PathLike | str, load, build):
    """The model cache: ``load(path)``, or ``build()`` (which saves it) when there is
    no entry, or only a stale one (``ValueError``, e.g. from :func:`check_metadata`),
    or a corrupt one (one :class:`CacheWarning` naming the file).

    Under a lock beside ``path``: a second process wanting the same entry waits
    for the first to build it, then loads it instead of building it again.
    """
    path = Path(path)
    with lock(path.with_suffix(".lock")):
        return load_or_rebuild(path, load, build, expected=(FileNotFoundError, ValueError))


def load_or_rebuild(path: os.PathLike | str, load, rebuild, expected=(FileNotFoundError,)):
    """``load(path)``, or ``rebuild()`` when there is no readable entry.

    Parameters
    ----------
    path : path-like
        The cache entry, named in the warning.
    load : callable
        ``load(path)`` returns the cached object.
    rebuild : callable
        ``rebuild()`` makes (and normally saves) the object afresh.
    expected : tuple of exception types
        Failures that simply mean "not cached yet, or cached for other
        inputs" (a missing file, stale metadata): rebuilt without a word.
        Any other exception raised by ``load`` (a truncated zip, a
        zero-byte pickle, a torch archive cut short) is a corrupt entry:
        one :class:`CacheWarning` naming the file, the entry is removed and
        rebuilt.  KeyboardInterrupt and SystemExit are never swallowed.

    Returns
    -------
    object
        What ``load`` or ``rebuild`` returned.
    """
    path = Path(path)
    try:
        return load(path)
    except tuple(expected):
        pass
    except Exception as err:  # noqa: BLE001 -- any unreadable entry is rebuilt, never fatal
        reason = f"{type(err).__name__}: {err}".splitlines()[0][:200]
        warnings.warn(f"{path} is unreadable ({reason}); rebuilding it", CacheWarning,
                      stacklevel=2)
        with contextlib.suppress(OSError):
            path.unlink()
    return rebuild()


def _nearest_folder(folder: Path, what: str, named: Path) -> Path:
    """The deepest existing folder of ``folder`` (itself, or a parent), where a
    folder that does not exist yet would be made.

    Raises
    ------
    OutputRefused
        When that nearest existing path is a file, or a symbolic link that
        leads nowhere (dangling, or a loop: ``mkdir`` would fail on it only
        after the work).
    """
    existing = Path(folder).absolute()
    while not os.path.lexists(existing) and existing != existing.parent:
        existing = existing.parent
    if existing.is_symlink() and not existing.exists():
        raise OutputRefused(f"{what} {named}: {existing} is a symbolic link that leads nowhere "
                            "(dangling, or a loop)")
    if not existing.is_dir():
        where = "is a file" if existing == named.absolute() else f"lies under the file {existing}"
        raise OutputRefused(f"{what} {named} {where}, not in a folder")
    return existing


def check_writable_dir(folder: os.PathLike | str, what: str, named=None) -> Path:
    """Make sure files can be written into ``folder``, before any work whose
    results would go there.  Nothing is left behind: a folder that does not
    exist yet is checked through its nearest existing parent, with a probe file
    of one byte that is written, flushed to the disk and removed (so that a
    full disk is found now, not after the work).

    Parameters
    ----------
    folder : path-like
    what : str
        Named in the error, e.g. ``"--html"``.
    named : path-like, optional
        The path the user gave, named in the error (default ``folder``).

    Raises
    ------
    OutputRefused
        One line naming ``what`` and ``folder`` (a ``ValueError``).
    """
    named = Path(folder if named is None else named)
    folder = Path(folder).absolute()
    existing = _nearest_folder(folder, what, named)
    probe = None
    try:
        fd, probe = tempfile.mkstemp(dir=existing, prefix=".crowdnav-write-test-")
        try:
            os.write(fd, b"\0")
            os.fsync(fd)
        finally:
            os.close(fd)
    except OSError as err:
        raise OutputRefused(f"{what} {named}: cannot write in {existing} "
                            f"({err.strerror})") from None
    finally:
        if probe is not None:
            with contextlib.suppress(OSError):
                os.unlink(probe)
    return folder


def check_writable_file(path: os.PathLike | str, what: str) -> Path:
    """Make sure ``path`` can be written (its folder writable, itself a regular
    file or nothing yet), before any work whose result would go there.

    Raises
    ------
    OutputRefused
        One line naming ``what`` and ``path`` (a ``ValueError``).
    """
    path = Path(path)
    if path.name in ("", ".", ".."):
        raise OutputRefused(f"{what} {path!s}: give a file name")
    if not path.is_symlink() and path.is_dir():
        raise OutputRefused(f"{what} {path} is a folder; give a file name")
    check_writable_dir(path.parent, what, named=path)
    check_target(path, what)
    if path.exists() and not os.access(path, os.W_OK):
        raise OutputRefused(f"{what} {path}: the file is read-only")
    return path


def save_checkpoint(state: dict, path: os.PathLike | str) -> Path:
    """Save a training's ``state`` (:func:`save_torch`) with the digest of the code
    that wrote it (:func:`source_digest`), which :func:`load_checkpoint` compares,
    and every crowdnav commit it was trained under (:func:`checkpoint_commits`)."""
    return save_torch({**state, "code": source_digest(), "commits": checkpoint_commits(path)},
                      path)


_CARRIED: dict = {}
"""Checkpoint path -> the commits of the checkpoint this process resumed there."""


def checkpoint_commits(path: os.PathLike | str) -> list:
    """The crowdnav commits a training at checkpoint ``path`` ran under: those of the
    checkpoint this process resumed (:func:`load_checkpoint`), then this one's
    (:func:`code_commit`)."""
    commits = list(_CARRIED.get(str(Path(path)), []))
    if code_commit() not in commits:
        commits.append(code_commit())
    return commits


_COMMIT: list = []


def code_commit() -> str:
    """The crowdnav commit of the code this process runs: the checkout's commit
    (``+dirty`` for uncommitted changes under ``crowdnav/``) when it was first
    asked, so every model a process trains names the code it loaded, even if the
    checkout moves on meanwhile; ``"unknown"`` outside a git checkout."""
    if not _COMMIT:
        root = Path(__file__).resolve().parents[1]
        try:
            head = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], check=True,
                                  capture_output=True, text=True).stdout.strip()
            dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--",
                                    "crowdnav"], check=True, capture_output=True,
                                   text=True).stdout.strip()
            _COMMIT.append(head + ("+dirty" if dirty else ""))
        except (OSError, subprocess.CalledProcessError):
            _COMMIT.append("unknown")
    return _COMMIT[0]


RESUME_ANYWAY = "CROWDNAV_RESUME_ANYWAY"
"""Set to 1 (``crowdnav train --resume-anyway``), a checkpoint written by other
code is resumed all the same.  An environment variable, so that the seeds
trained in worker processes see it too."""


def load_checkpoint(path: os.PathLike | str | None, key: dict,
                    resume_anyway: bool | None = None):
    """A training's checkpoint at ``path`` if it was written for ``key`` by this
    code, else None.

    The checkpoint is a dict :func:`save_checkpoint` wrote, whose entries include
    every item of ``key`` (the settings).  A missing file, or one written for
    another training, means starting afresh.  So does one that cannot be read,
    does not match its digest (a flipped byte, a cut-short write) or holds
    anything but tensors and plain values, with one warning: a checkpoint is a
    cache, never a reason to fail.  One written by other code (another
    :func:`source_digest`) is resumed only with ``resume_anyway`` (default: the
    environment variable :data:`RESUME_ANYWAY`); either way one warning says so.
    """
    if path is None:
        return None
    _CARRIED[str(Path(path))] = []  # afresh, unless resumed below
    if not Path(path).exists():
        return None
    try:
        saved = load_torch(path)
    except Exception as err:  # noqa: BLE001 - any unreadable file is rebuilt
        reason = f"{type(err).__name__}: {err}".splitlines()[0][:160]
        warnings.warn(f"{path}: unreadable checkpoint ({reason}); training starts afresh",
                      CacheWarning, stacklevel=2)
        return None
    if not isinstance(saved, dict) or any(_plain(saved.get(k)) != _plain(v)
                                          for k, v in key.items()):
        return None
    if saved.get("code") != source_digest():
        if resume_anyway is None:
            resume_anyway = os.environ.get(RESUME_ANYWAY, "") not in ("", "0")
        written = str(saved.get("code") or "unrecorded")[:12]
        then = ("resumed all the same (--resume-anyway)" if resume_anyway else
                "training starts afresh (--resume-anyway resumes it)")
        warnings.warn(f"{path}: written by other code (crowdnav source {written}, this is "
                      f"{source_digest()[:12]}); {then}", CacheWarning, stacklevel=2)
        if not resume_anyway:
            return None
    _CARRIED[str(Path(path))] = [c for c in saved.get("commits", []) if isinstance(c, str)]
    return saved


@contextlib.contextmanager
def lock(path: os.PathLike | str):
    """An exclusive lock on ``path`` (``flock``) for the ``with`` block; none where
    the platform has no ``fcntl``.  A second process wanting the same entry waits
    for the first to finish it, then loads it rather than building it again."""
    try:
        import fcntl  # POSIX only
    except ImportError:  # not on POSIX: no concurrent training to wait for
        yield
        return
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w") as file:  # closing it releases the lock
        fcntl.flock(file, fcntl.LOCK_EX)
        yield


def source_digest() -> str:
    """SHA-256 of crowdnav's own files: saved runs of its code are stale after any change."""
    root = Path(__file__).parent
    h = hashlib.sha256()
    for path in sorted(root.rglob("*")):
        if path.suffix in (".py", ".txt") and "__pycache__" not in path.parts:
            h.update(path.relative_to(root).as_posix().encode())
            h.update(path.read_bytes())
    return h.hexdigest()
