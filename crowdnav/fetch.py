"""Download the pinned data sets into the data home and verify them.

Three data sets (docs/design.md, "Data"), each from a pinned public source:

* ``grand-central``: a sparse, shallow git checkout of one folder of
  OpenTraj at a fixed commit, verified by git's own tree hash of the
  annotation folder, by the annotation digest and by sha256 of the two other
  files;
* ``cadrl_ros`` and ``paper-episodes``: single files fetched with pooch and
  checked against their sha256.

A download goes into a hidden folder beside its target and is moved into
place only once everything in it has been verified, so an interrupted or
corrupt download leaves nothing half-written behind.  An existing folder
that fails verification is never deleted without ``force=True``.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import pooch
import requests

from crowdnav.cache import OutputRefused, check_writable_dir
from crowdnav.data import DataError, annotation_digest, get_data_home

__all__ = ["DATASETS", "Dataset", "FileSource", "GitSource", "fetch", "status", "verify"]


@dataclass(frozen=True)
class GitSource:
    """A folder of a git repository at a fixed commit."""

    url: str
    commit: str
    folder: str

    def __str__(self) -> str:
        return f"{self.url} at {self.commit[:12]}, folder {self.folder}"


@dataclass(frozen=True)
class FileSource:
    """Files at ``base_url + file name``."""

    base_url: str

    def __str__(self) -> str:
        return self.base_url


@dataclass(frozen=True)
class Dataset:
    """A data set of the registry: where it comes from and how to check it."""

    name: str
    description: str
    source: GitSource | FileSource
    sha256: dict[str, str]
    git_trees: dict[str, str] = field(default_factory=dict)
    annotation_digest: str | None = None


DATASETS = {
    "grand-central": Dataset(
        name="grand-central",
        description="Grand Central Station trajectories (Yi, Li, Wang, CVPR 2015), via OpenTraj",
        source=GitSource(
            url="https://github.com/crowdbotp/OpenTraj.git",
            commit="97ec1d5e1b579f26febeaa9083705952deac338a",
            folder="datasets/GC",
        ),
        sha256={
            "reference.jpg": "a8672390a2a392b4ec63310f7d6c177d11a95a1e9d3ed609293cf56267f584d1",
            "H.json": "56768a46651ecbbfb5a6d7f82893e196f9ef15fd65dec14b2940f1d8a6e15afe",
        },
        git_trees={"Annotation": "073565c289d00080301e4d5c19a13a145f08db7f"},
        annotation_digest="c15e262c365471d1c3d49b146eb82966669cdf838753ae52f3a7d42998b8f8d8",
    ),
    "cadrl_ros": Dataset(
        name="cadrl_ros",
        description="pre-trained GA3C-CADRL network (Everett, Chen, How, IROS 2018)",
        source=FileSource(
            "https://raw.githubusercontent.com/mit-acl/cadrl_ros/"
            "8549a799bb12a1656d36c98837d5133754725972/checkpoints/"
        ),
        sha256={
            "network_01900000.data-00000-of-00001":
                "2fa944a6f206c9b7d801997dae74572b263ed190a0743ac72b822b1e2b23e38a",
            "network_01900000.index":
                "c662b005f25bdc792b763a2d5a4bb8f4a5c9b786fc8ae564561a037275cb3900",
            "network_01900000.meta":
                "f21ecfa374c5161ab6d7a9e0f1acb2b20d0409818072a51db8237e835efdd18c",
        },
    ),
    "paper-episodes": Dataset(
        name="paper-episodes",
        description="the paper authors' 975 evaluation episodes and their per-episode results",
        source=FileSource(
            "https://raw.githubusercontent.com/avgaydashenko/cuddly-robot-part-2/"
            "7feede486bb31e380a1a8568c16fcc0e94c4b938/src/"
        ),
        sha256={
            "gen_paths.npy": "3bde355faa4fd754b32dccb0729b6b109614bd02fd71f8416795864c0e94eda8",
            "results.npy": "1c83b69eb5d6c24116ab58bd5fe7461970141fbd7eedc04ee3d5838b616aea84",
        },
    ),
}


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _problems(dataset: Dataset, folder: Path) -> list[str]:
    """What is wrong with ``folder`` as a copy of ``dataset`` (empty: nothing)."""
    if not folder.is_dir():
        return [f"{folder} does not exist"]
    problems = []
    for name, expected in dataset.sha256.items():
        path = folder / name
        if not path.is_file():
            problems.append(f"{path} is missing")
        elif (actual := _sha256(path)) != expected:
            problems.append(f"{path} has sha256 {actual}, expected {expected}")
    if dataset.annotation_digest is not None:
        annotations = folder / "Annotation"
        if not annotations.is_dir():
            problems.append(f"{annotations} is missing")
            return problems
        try:
            actual = annotation_digest(annotations)
        except DataError as err:  # a file that cannot be read: named, not a traceback
            problems.append(str(err))
            return problems
        if actual != dataset.annotation_digest:
            problems.append(
                f"{annotations} has annotation digest {actual}, "
                f"expected {dataset.annotation_digest}"
            )
    return problems


def _resolve(names) -> list[Dataset]:
    names = list(DATASETS) if not names else list(names)
    unknown = [n for n in names if n not in DATASETS]
    if unknown:
        raise ValueError(f"unknown data set(s) {unknown}; known: {', '.join(DATASETS)}")
    return [DATASETS[n] for n in names]


def verify(name: str, data_home=None) -> list[str]:
    """Check one data set in the data home against its digests.

    Returns
    -------
    list of str
        The problems found; empty when the copy is complete and intact.
    """
    (dataset,) = _resolve([name])
    return _problems(dataset, get_data_home(data_home) / dataset.name)


def verify_used(names, data_home=None, annotations: str | None = None) -> None:
    """Check the data sets a command reads, where it reads them.

    Parameters
    ----------
    names : iterable of str
        Data sets whose pinned files (sha256) are checked.
    data_home : path-like, optional
    annotations : str, optional
        The annotation digest of the trajectories already loaded
        (:attr:`crowdnav.data.Trajectories.digest`): checked against the
        pinned one at no cost, since loading computed it.

    Raises
    ------
    DataError
        Naming the first file that is not the pinned one and how to fix it.
    """
    home = get_data_home(data_home)
    problems = []
    if annotations is not None:
        expected = DATASETS["grand-central"].annotation_digest
        if annotations != expected:
            problems.append(f"the annotations in {home / 'grand-central' / 'Annotation'} have "
                            f"digest {annotations[:16]}..., not the pinned {expected[:16]}... "
                            "(a file missing, changed or added)")
    for dataset in _resolve(names):
        folder = home / dataset.name
        for name, expected in dataset.sha256.items():
            path = folder / name
            if not path.is_file():
                problems.append(f"{path} is missing")
            elif _sha256(path) != expected:
                problems.append(f"{path} is not the pinned file (sha256 differs)")
    if problems:
        more = f" (and {len(problems) - 1} more)" if len(problems) > 1 else ""
        raise DataError(f"{problems[0]}{more}. Run `crowdnav fetch --check` to see what "
                        "differs and `crowdnav fetch --force NAME` to restore it, or pass "
                        "--no-verify to run on the data as it is, at the risk of numbers that "
                        "are not the pinned data's.", home)


def status(data_home=None) -> dict[str, list[str]]:
    """:func:`verify` for every data set of the registry."""
    return {name: verify(name, data_home) for name in DATASETS}


def fetch(names=None, data_home=None, sources=None, force: bool = False, progress: bool = True):
    """Download data sets into the data home, verify them, and move them into place.

    Parameters
    ----------
    names : iterable of str, optional
        Keys of :data:`DATASETS`; all of them by default.
    data_home : path-like, optional
        See :func:`crowdnav.data.get_data_home`.
    sources : dict of str to GitSource or FileSource, optional
        Replace the pinned source of some data sets (a mirror).  The digests
        stay the registry's, so a mirror must serve identical bytes.
    force : bool, default False
        Replace a folder that exists but fails verification.  Without it
        such a folder is left untouched and an error says so.
    progress : bool, default True
        Show download progress.

    Returns
    -------
    list of pathlib.Path
        The folders of the requested data sets, all verified.

    Raises
    ------
    DataError
        Naming the data set, the source and the ``CROWDNAV_DATA``
        alternative, when a download fails or does not verify.
    """
    home = get_data_home(data_home)
    datasets = _resolve(names)
    if home.exists() and not home.is_dir():
        raise DataError(f"the data home {home} is a file, not a folder; pass --data-home a "
                        "folder (or set CROWDNAV_DATA to one)", home)
    sources = dict(sources or {})
    folders = []
    for dataset in datasets:
        target = home / dataset.name
        if target.exists():
            problems = _problems(dataset, target)
            if not problems:
                folders.append(target)
                continue
            if not force:
                raise DataError(
                    f"{target} exists but does not verify ({problems[0]}"
                    f"{f', and {len(problems) - 1} more' if len(problems) > 1 else ''}). "
                    f"Move it away, or run `crowdnav fetch --force {dataset.name}` to replace it.",
                    target,
                )
            _check_only_ours(dataset, target)
        _check_writable_home(home)
        source = sources.get(dataset.name, dataset.source)
        _download(dataset, source, home, target, progress)
        folders.append(target)
    return folders


def _check_writable_home(home: Path) -> None:
    """Before a download: the data home can be written (a read-only one fails now,
    in one line, not in the middle of the download)."""
    try:
        check_writable_dir(home, "the data home")
    except OutputRefused as err:
        raise DataError(f"{err}; pass --data-home a folder you can write (or set "
                        "CROWDNAV_DATA to one)", home) from None


def _check_only_ours(dataset: Dataset, folder: Path) -> None:
    """``--force`` replaces a data set's folder whole: refuse it when the folder
    holds anything but the data set's own files (a file of the user's would be
    deleted with it)."""
    own = set(dataset.sha256)
    if dataset.annotation_digest is not None:
        own.add("Annotation")
    foreign = sorted(p.name for p in folder.iterdir() if p.name not in own)
    annotations = folder / "Annotation"
    if "Annotation" in own and annotations.is_dir():
        foreign += sorted(f"Annotation/{p.name}" for p in annotations.iterdir()
                          if p.suffix != ".txt" or not p.is_file())
    if foreign:
        more = f" and {len(foreign) - 3} more" if len(foreign) > 3 else ""
        raise DataError(f"{folder} holds files that are not part of {dataset.name} "
                        f"({', '.join(foreign[:3])}{more}); --force replaces the folder whole, "
                        "so move them out first", folder)


def _download(dataset: Dataset, source, home: Path, target: Path, progress: bool) -> None:
    home.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=f".{dataset.name}.partial-", dir=home))
    try:
        try:
            if isinstance(source, GitSource):
                out = _git_checkout(dataset, source, staging, progress)
            else:
                out = _pooch_files(dataset, source, staging, progress)
        except (OSError, ValueError, subprocess.SubprocessError) as err:
            raise _fetch_error(dataset, source, home, err) from err
        problems = _problems(dataset, out)
        if problems:
            raise _fetch_error(dataset, source, home, "; ".join(problems))
        if target.exists():  # only reached with force=True
            shutil.rmtree(target)
        os.replace(out, target)
    finally:
        shutil.rmtree(staging, ignore_errors=True)


def _fetch_error(dataset: Dataset, source, home: Path, reason) -> DataError:
    return DataError(
        f"Could not fetch {dataset.name} ({dataset.description}) from {source}: "
        f"{str(reason).rstrip('.')}. "
        f"Nothing was written to {home / dataset.name}. Check the network and try again, "
        f"or set CROWDNAV_DATA to a data home that already holds {dataset.name} "
        "(a copy made on another machine works).",
        home / dataset.name,
    )


def _pooch_files(dataset: Dataset, source: FileSource, staging: Path, progress: bool) -> Path:
    logger = pooch.get_logger()
    level = logger.level
    if not progress:
        logger.setLevel("WARNING")
    out = staging / dataset.name
    out.mkdir()
    try:
        for name, digest in dataset.sha256.items():
            _pooch_one(source.base_url + name, name, digest, out, progress)
    finally:
        logger.setLevel(level)
    return out


def _pooch_one(url: str, name: str, digest: str, out: Path, progress: bool) -> None:
    try:
        # pooch downloads to a temporary file and keeps it only when the hash
        # matches; a mismatch raises ValueError and removes the download.
        pooch.retrieve(url, known_hash=f"sha256:{digest}", fname=name, path=out,
                       progressbar=progress)
    except requests.RequestException as err:
        raise OSError(f"{name}: {err}") from err


def _git(args, cwd: Path, progress: bool) -> None:
    try:
        result = subprocess.run(
            ["git", *args],
            cwd=cwd,
            stdout=subprocess.PIPE,
            stderr=None if progress else subprocess.PIPE,
            text=True,
            env={**os.environ, "GIT_TERMINAL_PROMPT": "0"},
        )
    except FileNotFoundError:
        raise OSError("git is needed to fetch this data set and was not found on PATH") from None
    if result.returncode:
        detail = (result.stderr or "").strip().splitlines()
        raise OSError(f"`git {' '.join(args)}` failed" + (f": {detail[-1]}" if detail else ""))


def _git_output(args, cwd: Path) -> str:
    return subprocess.run(
        ["git", *args], cwd=cwd, capture_output=True, text=True, check=True
    ).stdout.strip()


def _git_checkout(dataset: Dataset, source: GitSource, staging: Path, progress: bool) -> Path:
    """A shallow, blob-less, sparse checkout of one folder at one commit."""
    repo = staging / "repo"
    repo.mkdir()
    quiet = [] if progress else ["--quiet"]
    _git(["init", "--quiet"], repo, progress)
    _git(["remote", "add", "origin", source.url], repo, progress)
    _git(["fetch", *quiet, "--depth", "1", "--filter=blob:none", "origin", source.commit],
         repo, progress)
    _git(["sparse-checkout", "set", "--no-cone", f"/{source.folder}/"], repo, progress)
    _git(["-c", "advice.detachedHead=false", "checkout", *quiet, source.commit], repo, progress)
    if _git_output(["rev-parse", "HEAD"], repo) != source.commit:
        raise ValueError(f"the checkout is not at commit {source.commit}")
    for sub, tree in dataset.git_trees.items():
        actual = _git_output(["rev-parse", f"HEAD:{source.folder}/{sub}"], repo)
        if actual != tree:
            raise ValueError(f"git tree of {sub} is {actual}, expected {tree}")
    out = staging / dataset.name
    os.replace(repo / source.folder, out)
    return out
