"""Output folders: never the sources, replaced only when crowdnav made them,
written by one command at a time.

Three rules, for every command that writes a folder of results:

* a folder inside the checkout's sources (``notebooks/``, ``models/``, the
  package ``crowdnav/``) is refused, so that an executed copy never lands
  over the notebook it was run from (:func:`check_not_source`);
* a command that *replaces* a folder whole (``crowdnav book`` does, so that
  no page of an older build is left in it) replaces only a folder that it
  made itself: it leaves a marker file (:data:`MARKER`) in what it makes, and
  refuses a folder that holds anything else, in one line
  (:func:`check_replaceable`, :func:`replace_folder`);
* two builds into the same folder take turns (:func:`exclusive`): the second
  says so in one line and waits.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import sys
import tempfile
from pathlib import Path

from crowdnav.cache import OutputRefused

__all__ = ["MARKER", "SOURCES", "check_not_source", "check_replaceable", "exclusive",
           "replace_folder"]

PACKAGE = Path(__file__).resolve().parent
SOURCES = ("notebooks", "models", "crowdnav")
"""The checkout's folders of sources: no output folder may lie inside one.
``models/`` is written on purpose only, by ``crowdnav train --out models/``."""

MARKER = ".crowdnav-made"
"""The file a command leaves in a folder it made, naming the command; a later
run of the same command may replace such a folder whole, and no other."""

_SHOWN = 5  # files named in a refusal


def _source_folders() -> list[Path]:
    """The package's folder, and the checkout's sources when it runs from one."""
    root = PACKAGE.parent
    if not (root / "pyproject.toml").is_file():
        return [PACKAGE]  # an installed copy: no notebooks/ or models/ of its own
    return [root / name for name in SOURCES]


def check_not_source(folder: os.PathLike | str, what: str, sources=()) -> Path:
    """Refuse an output folder inside the checkout's ``notebooks/``, ``models/``
    or ``crowdnav/`` (or inside one of ``sources``, e.g. the folder of the
    notebooks a run executes).

    Raises
    ------
    OutputRefused
        One line naming ``what``, ``folder`` and the source folder.
    """
    # realpath, not Path.resolve: a loop of links is for the writability check to
    # name, not a RuntimeError here.
    resolved = Path(os.path.realpath(folder))
    for source in [*_source_folders(), *map(Path, sources)]:
        source = Path(os.path.realpath(source))
        if resolved == source or source in resolved.parents:
            raise OutputRefused(f"{what} {folder} is inside {source}, which holds sources; "
                                "name a folder of its own for the outputs (e.g. under build/)")
    return Path(folder)


def check_replaceable(folder: os.PathLike | str, maker: str, what: str) -> Path:
    """Make sure ``folder`` may be replaced whole by ``maker``: it does not
    exist, or is an empty folder, or one that ``maker`` made (its
    :data:`MARKER` names it).  Checked before the work, and again before the
    replacement.

    Raises
    ------
    OutputRefused
        One line naming ``what``, ``folder`` and some of what it holds.
    """
    folder = Path(folder)
    if not os.path.lexists(folder):
        return folder
    if folder.is_symlink():
        raise OutputRefused(f"{what} {folder} is a symbolic link; {maker} replaces only a "
                            "folder it made itself: name a new folder")
    if not folder.is_dir():
        raise OutputRefused(f"{what} {folder} is a file, not a folder")
    if _made_by(folder) == maker:
        return folder
    held = sorted(p.name for p in folder.iterdir())
    if held:
        more = f" and {len(held) - _SHOWN} more" if len(held) > _SHOWN else ""
        raise OutputRefused(f"{what} {folder} holds files {maker} did not make "
                            f"({', '.join(held[:_SHOWN])}{more}), and would be replaced whole; "
                            "name a new or empty folder (or empty this one yourself)")
    return folder


def _made_by(folder: Path) -> str | None:
    try:
        return (folder / MARKER).read_text(encoding="utf-8").splitlines()[0].strip()
    except (OSError, UnicodeDecodeError, IndexError):
        return None


def replace_folder(staged: os.PathLike | str, folder: os.PathLike | str, maker: str,
                   what: str) -> Path:
    """Move the finished folder ``staged`` (beside ``folder``, on its file
    system) to ``folder``, marked as ``maker``'s; the folder it replaces goes
    only after the new one is in place, and only if :func:`check_replaceable`
    allows it.
    """
    staged, folder = Path(staged), Path(folder)
    (staged / MARKER).write_text(f"{maker}\nThis folder was made by `{maker}`, which "
                                 "replaces it whole on its next run.\n", encoding="utf-8")
    check_replaceable(folder, maker, what)
    old = None
    if folder.exists():
        old = Path(tempfile.mkdtemp(dir=folder.parent, prefix=f".{folder.name}.old-"))
        os.replace(folder, old / folder.name)
    try:
        os.replace(staged, folder)
    except BaseException:
        if old is not None:  # the old folder back, as it was
            os.replace(old / folder.name, folder)
        raise
    finally:
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
    return folder


@contextlib.contextmanager
def exclusive(folder: os.PathLike | str, what: str):
    """Hold the lock of ``folder`` for the block: one writer at a time.

    The lock is a hidden file beside the folder (``.NAME.lock``), locked with
    ``flock``; a second writer prints one line that it waits, then waits.
    Where there is no ``fcntl`` (not POSIX), there is no lock.
    """
    try:
        import fcntl  # POSIX only
    except ImportError:  # pragma: no cover - not POSIX
        yield
        return
    folder = Path(folder).absolute()
    folder.parent.mkdir(parents=True, exist_ok=True)
    with open(folder.with_name(f".{folder.name}.lock"), "a") as handle:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            print(f"{what} {folder}: another build is writing it; waiting for it to finish",
                  file=sys.stderr, flush=True)
            fcntl.flock(handle, fcntl.LOCK_EX)
        yield  # closing the file releases the lock
