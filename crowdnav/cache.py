"""Atomic writes and self-healing loads for every file crowdnav saves.

A save that is interrupted (Ctrl-C, SIGTERM, a full disk) must never leave
a half-written file where a later run would take it for finished: every
writer here writes a temporary file in the target's own folder (so the
rename stays on one file system) and renames it over the target only once
the bytes are complete.  A reader that meets a corrupt entry anyway (a file
copied in by hand, a disk error) rebuilds it with one warning line naming
the file, instead of failing on every later run.
"""

from __future__ import annotations

import contextlib
import errno
import hashlib
import os
import pickle
import stat
import tempfile
import warnings
from pathlib import Path

import numpy as np

__all__ = ["CacheWarning", "CorruptEntry", "atomic_write", "cached", "check_metadata",
           "OutputRefused", "check_target",
           "check_writable_dir", "check_writable_file", "load_checkpoint", "load_model",
           "load_or_rebuild", "load_pickle", "load_torch", "lock", "save_model", "save_npz",
           "save_pickle", "save_torch", "source_digest", "write_bytes", "write_text"]

_PICKLE_MAGIC = b"crowdnav pickle sha256 "


class CacheWarning(UserWarning):
    """A cache entry could not be read and is being rebuilt."""


class CorruptEntry(Exception):
    """A cache entry's bytes do not match their digest.  Not a ValueError (which
    :func:`load_or_rebuild` takes for "stale"), so it is rebuilt with a warning."""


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
    digest = hashlib.sha256(payload).hexdigest().encode()
    return write_bytes(path, _PICKLE_MAGIC + digest + b"\n" + payload)


def load_pickle(path: os.PathLike | str):
    """What :func:`save_pickle` wrote.

    Raises
    ------
    ValueError
        When the file is not one :func:`save_pickle` wrote (an older format).
    CorruptEntry
        When its bytes no longer match their digest (truncated, altered).
    """
    data = Path(path).read_bytes()
    head, _, payload = data.partition(b"\n")
    if not head.startswith(_PICKLE_MAGIC):
        raise ValueError(f"{path}: not a crowdnav pickle (an older cache format?)")
    if hashlib.sha256(payload).hexdigest().encode() != head[len(_PICKLE_MAGIC):]:
        raise CorruptEntry("the bytes do not match their digest (truncated or altered)")
    return pickle.loads(payload)


def save_torch(obj, path: os.PathLike | str) -> Path:
    """``torch.save`` of ``obj`` into ``path``, atomically."""
    import torch  # heavy and optional: only the learned models need it

    with atomic_write(path) as tmp:
        torch.save(obj, tmp)
    return Path(path)


def load_torch(path: os.PathLike | str):
    """What :func:`save_torch` wrote (any pickled object, not only tensors)."""
    import torch  # heavy and optional: only the learned models need it

    return torch.load(path, weights_only=False)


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
        ``dump(obj, file)``: ``torch.save``, or ``joblib.dump`` with its options.
    **payload
        The model's own entries (``state_dict=...``, ``model=...``), saved after
        the metadata in this order.
    """
    path = Path(path)
    with atomic_write(path, suffix=path.suffix) as tmp:
        dump({"metadata": metadata, **payload}, tmp)
    return path


def check_metadata(path: os.PathLike | str, metadata: dict, expect: dict | None) -> None:
    """Raise ``ValueError`` naming ``path`` and the first item of ``expect`` that
    ``metadata`` records otherwise (the entry is stale: retrained, not reused)."""
    for key, value in (expect or {}).items():
        if metadata.get(key) != value:
            raise ValueError(f"{path}: {key} is {metadata.get(key)!r}, expected {value!r}")


def load_model(path: os.PathLike | str, read, expect: dict | None = None) -> tuple[dict, dict]:
    """A model :func:`save_model` wrote, and its metadata, checked against ``expect``.

    Parameters
    ----------
    path : path-like
    read : callable
        ``read(path)``: :func:`load_torch` or ``joblib.load``.
    expect : dict, optional
        Metadata the model must carry (:func:`check_metadata`).

    Returns
    -------
    saved : dict
        Everything that was saved (``{}`` for a file of another layout).
    metadata : dict
    """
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


def load_checkpoint(path: os.PathLike | str | None, key: dict):
    """A training's checkpoint at ``path`` if it was written for ``key``, else None.

    The checkpoint is a ``torch.save``-d dict whose entries include every
    item of ``key``.  A missing file, one written for another training, or
    one that cannot be read (an interrupted write, say) means starting
    afresh -- with one warning for the unreadable one: a checkpoint is a
    cache, never a reason to fail.
    """
    import torch  # heavy and optional: only the learned models need it

    if path is None or not Path(path).exists():
        return None
    try:
        saved = torch.load(path, weights_only=False)
    except Exception as err:  # noqa: BLE001 - any unreadable file is rebuilt
        warnings.warn(f"{path}: unreadable checkpoint ({err.__class__.__name__}); training "
                      "starts afresh", CacheWarning, stacklevel=2)
        return None
    if not isinstance(saved, dict) or any(saved.get(k) != v for k, v in key.items()):
        return None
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
