"""Outputs are plain files in plain folders, and nothing is deleted that crowdnav
did not write: a target that is not a regular file is refused (a named pipe, a
device, a symbolic link, one that leads nowhere), before any work; an output
folder among the sources is refused; ``crowdnav book`` replaces only the folder
of its own earlier build, one build at a time; a full disk or a read-only file
system is one line naming the file; arguments with no effect or no sense are
said so."""

import errno
import json
import os
import shutil
import stat
import subprocess
import sys
import time
import types
from pathlib import Path

import pytest

from crowdnav import book, cache, cli, experiment, fetch, outputs, reproduce
from crowdnav.data import DataError, load_grand_central
from crowdnav.training import behavior_cnn as cnn_training
from crowdnav.training import ppo
from tests.helpers import refused

ROOT = Path(__file__).resolve().parents[1]
GOLDEN = ROOT / "tests" / "notebooks"



def no_work(*args, **kwargs):
    pytest.fail("the work started before the refusal")


# ------------------------------------------------------- targets that are not regular files

def _targets(tmp_path):
    """Names that exist and are not regular files, by what they are."""
    (tmp_path / "real.csv").write_text("kept")
    made = {}
    os.mkfifo(tmp_path / "fifo")
    made["fifo"] = "a named pipe"
    os.symlink("real.csv", tmp_path / "link")
    made["link"] = "a symbolic link (to real.csv)"
    os.symlink("nowhere", tmp_path / "dangling")
    made["dangling"] = "a symbolic link that leads nowhere"
    os.symlink("loop", tmp_path / "loop")
    made["loop"] = "a symbolic link that leads nowhere"
    os.symlink("/dev/full", tmp_path / "to-dev-full")
    made["to-dev-full"] = "a symbolic link (to /dev/full)"
    try:  # a device node of its own (root only): /dev/full's numbers
        os.mknod(tmp_path / "device", stat.S_IFCHR | 0o666, os.makedev(1, 7))
        made["device"] = "a device"
    except (PermissionError, AttributeError):
        pass
    return made


def _snapshot(tmp_path):
    return {p.name: (os.lstat(p).st_mode, os.readlink(p) if p.is_symlink() else None)
            for p in tmp_path.iterdir()}


def test_the_atomic_write_refuses_a_target_that_is_not_a_regular_file(tmp_path):
    made = _targets(tmp_path)
    before = _snapshot(tmp_path)
    for name, kind in made.items():
        with pytest.raises(cache.OutputRefused, match=kind.replace("(", r"\(").replace(
                ")", r"\)")) as err:
            cache.write_text(tmp_path / name, "new")
        assert name in str(err.value) and "\n" not in str(err.value)
    # Nothing was replaced, nothing written through the links, no debris.
    assert _snapshot(tmp_path) == before
    assert (tmp_path / "real.csv").read_text() == "kept"
    assert stat.S_ISCHR(os.stat("/dev/full").st_mode)


def test_evaluate_out_that_is_not_a_regular_file_is_refused_before_any_work(
        tmp_path, monkeypatch, capsys):
    made = _targets(tmp_path)
    monkeypatch.setattr(experiment, "load_scene", no_work)
    for name, kind in made.items():
        line = refused(["evaluate", "--out", str(tmp_path / name)], capsys)
        assert line.startswith("crowdnav evaluate: --out") and name in line and kind in line


@pytest.mark.parametrize("parent", ["dangling", "loop"])
def test_evaluate_out_under_a_link_that_leads_nowhere_is_refused_before_any_work(
        parent, tmp_path, monkeypatch, capsys):
    _targets(tmp_path)
    monkeypatch.setattr(experiment, "load_scene", no_work)
    line = refused(["evaluate", "--out", str(tmp_path / parent / "sub" / "records.csv")],
                   capsys)
    assert "--out" in line and f"{parent} is a symbolic link that leads nowhere" in line
    assert not os.path.exists(tmp_path / parent)  # nothing made through it


def test_train_out_under_a_file_or_a_loop_is_refused_before_training(
        tmp_path, monkeypatch, capsys):
    _targets(tmp_path)
    monkeypatch.setattr(ppo, "train_seeds", no_work)
    monkeypatch.setattr(cnn_training, "train_behavior_cnn", no_work)
    line = refused(["train", "ego-grid", "--out", str(tmp_path / "real.csv" / "models")],
                   capsys)
    assert "--out" in line and "lies under the file" in line
    line = refused(["train", "behavior-cnn", "--out", str(tmp_path / "loop")], capsys)
    assert "--out" in line and "leads nowhere" in line


# ------------------------------------------------- full disks and read-only file systems

def _namespaces_work() -> bool:
    try:
        return subprocess.run(["unshare", "--user", "--map-root-user", "--mount", "sh", "-c",
                               "mount -t tmpfs -o size=64k none /mnt"],
                              capture_output=True, timeout=30).returncode == 0
    except (OSError, subprocess.SubprocessError):
        return False


# In a mount namespace of its own (seen by that process only), FULL is a small
# tmpfs filled to the last byte and RO a read-only one: a real full disk and a
# real read-only file system.  Each case runs the command with its work
# replaced by an exit 99 that must never be reached.
_CASES = {
    "evaluate --out": ("experiment.load_scene", ["evaluate", "--out", "{FULL}/records.csv"]),
    "train --out": ("ppo.train_seeds", ["train", "ego-grid", "--out", "{FULL}/models"]),
    "reproduce --output": ("reproduce._run_all",
                           ["reproduce", "--no-fetch", "--output", "{FULL}/nb",
                            "--figures", "{FULL}/fig", "--html", "{FULL}/html"]),
    "reproduce --html": ("reproduce._run_all",
                         ["reproduce", "--no-fetch", "--output", "{OK}/nb",
                          "--figures", "{OK}/fig", "--html", "{FULL}/html"]),
    "fetch read-only": ("fetch._download",
                        ["fetch", "--data-home", "{RO}/home", "paper-episodes"]),
    "train read-only": ("ppo.train_seeds", ["train", "ego-grid", "--out", "{RO}/models"]),
}

_SCRIPT = """
import contextlib, errno, io, json, os, sys
from crowdnav import cache, cli, experiment, fetch, reproduce
from crowdnav.training import ppo

def fill(folder):  # write until the file system says it is full
    fd = os.open(os.path.join(folder, "filler"), os.O_WRONLY | os.O_CREAT)
    try:
        while True:
            os.write(fd, b"x" * 4096)
    except OSError as err:
        assert err.errno == errno.ENOSPC, err
    finally:
        os.close(fd)

def never(*args, **kwargs):
    sys.exit(99)

results = {}
target = os.path.join(FULL, "records.csv")
with open(target, "w") as f:
    f.write("old")
try:  # a write that fills the disk on the way
    cache.write_bytes(target, b"x" * 1_000_000)
    results["write"] = "written"
except cache.OutputRefused as err:
    results["write"] = [str(err), open(target).read(), sorted(os.listdir(FULL))]
fill(FULL)
for case, (stub, argv) in CASES.items():
    module, name = stub.split(".")
    setattr(globals()[module], name, never)
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        try:
            code = cli.main([a.format(FULL=FULL, RO=RO, OK=OK) for a in argv])
        except SystemExit as exit_:
            code = exit_.code
    results[case] = [code, err.getvalue()]
print(json.dumps(results))
"""


@pytest.fixture(scope="module")
def small_file_systems(tmp_path_factory):
    if not sys.platform.startswith("linux") or not _namespaces_work():
        pytest.skip("needs unshare: small file systems of its own")
    tmp = tmp_path_factory.mktemp("fs")
    full, ro, ok = tmp / "full", tmp / "ro", tmp / "ok"
    for folder in (full, ro, ok):
        folder.mkdir()
    shell = (f'mount -t tmpfs -o size=256k full "{full}" && '
             f'mount -t tmpfs -o ro,size=64k ro "{ro}" && exec "$0" -c "$1"')
    script = f"FULL, RO, OK = {str(full)!r}, {str(ro)!r}, {str(ok)!r}\nCASES = {_CASES!r}\n"
    done = subprocess.run(["unshare", "--user", "--map-root-user", "--mount", "sh", "-c", shell,
                           sys.executable, script + _SCRIPT], capture_output=True, text=True,
                          timeout=600, env={**os.environ, "CROWDNAV_CACHE": str(tmp / "cache")})
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout.splitlines()[-1]), {"FULL": full, "RO": ro, "OK": ok}


def _one_line(results, case):
    code, err = results[case]
    assert code == 2, err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    return err.strip()


@pytest.mark.parametrize("case, named", [
    ("evaluate --out", "{FULL}/records.csv"), ("train --out", "{FULL}/models"),
    ("reproduce --output", "{FULL}/nb"), ("reproduce --html", "{FULL}/html"),
])
def test_a_full_disk_is_one_line_naming_the_file_before_any_work(case, named,
                                                                 small_file_systems):
    results, folders = small_file_systems
    line = _one_line(results, case)
    option = case.split()[1]
    assert line.startswith(f"crowdnav {case.split()[0]}: {option} "
                           f"{named.format(**folders)}: cannot write in {folders['FULL']}")
    assert line.endswith("(No space left on device)")


def test_a_disk_that_fills_during_a_write_is_one_line_and_leaves_the_old_file(
        small_file_systems):
    results, folders = small_file_systems
    message, old, left = results["write"]
    assert message == f"could not write {folders['FULL'] / 'records.csv'}: No space left on device"
    assert old == "old" and left == ["records.csv"]  # and no half-written debris


@pytest.mark.parametrize("case, what", [("fetch read-only", "the data home"),
                                        ("train read-only", "--out")])
def test_a_read_only_file_system_is_one_line_before_any_work(case, what, small_file_systems):
    results, folders = small_file_systems
    line = _one_line(results, case)
    assert f"{what} {folders['RO']}/" in line and "(Read-only file system)" in line


def test_an_os_error_in_a_command_is_one_line_naming_the_file(monkeypatch, capsys):
    def full(args):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), "/somewhere/01_data.ipynb")

    monkeypatch.setattr(cli, "_evaluate", full)
    line = refused(["evaluate"], capsys)
    assert line == "crowdnav evaluate: /somewhere/01_data.ipynb: No space left on device"


# ------------------------------------------------------------ output folders and sources

@pytest.mark.parametrize("option, folder", [
    ("--output", "notebooks"), ("--output", "notebooks/run"), ("--figures", "models"),
    ("--html", "crowdnav/html"),
])
def test_reproduce_refuses_an_output_folder_among_the_sources(option, folder, tmp_path,
                                                              kernel_env, monkeypatch, capsys):
    monkeypatch.setattr(reproduce, "_run_all", no_work)
    sources = {p: p.stat().st_mtime_ns for p in (ROOT / "notebooks").iterdir()}
    argv = ["reproduce", "--smoke", "--no-fetch", "--output", str(tmp_path / "out"),
            "--figures", str(tmp_path / "fig"), "--html", str(tmp_path / "html")]
    argv[argv.index(option) + 1] = str(ROOT / folder)
    line = refused(argv, capsys)
    assert option in line and "holds sources" in line
    assert {p: p.stat().st_mtime_ns for p in (ROOT / "notebooks").iterdir()} == sources


def test_reproduce_refuses_the_folder_of_the_notebooks_it_runs(tmp_path, kernel_env,
                                                               monkeypatch):
    monkeypatch.setattr(reproduce, "_run_all", no_work)
    shutil.copy(ROOT / "notebooks" / "01_data.ipynb", tmp_path)
    with pytest.raises(cache.OutputRefused, match="holds sources"):
        reproduce.run(notebooks=tmp_path, output_dir=tmp_path, figures_dir=tmp_path / "f",
                      fetch_missing=False, log=lambda *a: None)


@pytest.mark.parametrize("command", ["book", "reproduce"])
@pytest.mark.parametrize("parent", ["dangling", "loop"])
def test_an_output_folder_under_a_link_that_leads_nowhere_is_one_line(
        command, parent, tmp_path, kernel_env, fake_book, monkeypatch, capsys):
    _targets(tmp_path)
    monkeypatch.setattr(reproduce, "_run_all", no_work)
    argv = {"book": ["book", "--notebooks", str(GOLDEN)], "reproduce": ["reproduce",
            "--no-fetch", "--figures", str(tmp_path / "fig"), "--html", str(tmp_path / "h")]}
    line = refused([*argv[command], "--output", str(tmp_path / parent / "site")], capsys)
    assert "--output" in line and f"{parent} is a symbolic link that leads nowhere" in line


def test_a_folder_beside_the_sources_is_fine(tmp_path):
    assert outputs.check_not_source(ROOT / "build" / "notebooks", "--output")
    assert outputs.check_not_source(tmp_path, "--output")


# ------------------------------------------------------------------------- the book

def fake_sphinx(log: Path | None = None, release: Path | None = None):
    """Jupyter Book's build, stood in for: an ``index.html``, once ``release``
    exists (at most a minute).  The folder logic of :func:`crowdnav.book.build`
    (checks, staging, marker, replacement, lock) is what runs for real."""
    def run(args, **kwargs):
        if log is not None:
            with open(log, "a") as f:
                f.write(f"start {os.getpid()}\n")
        deadline = time.time() + 60
        while release is not None and not release.exists() and time.time() < deadline:
            time.sleep(0.05)
        html = Path(args[args.index("--path-output") + 1]) / "_build" / "html"
        html.mkdir(parents=True)
        (html / "index.html").write_text(f"<p>built by {os.getpid()}</p>")
        if log is not None:
            with open(log, "a") as f:
                f.write(f"end {os.getpid()}\n")
        return subprocess.CompletedProcess(args, 0)

    return types.SimpleNamespace(run=run, STDOUT=subprocess.STDOUT)


@pytest.fixture
def fake_book(monkeypatch):
    monkeypatch.setattr(book, "subprocess", fake_sphinx())


def test_the_book_refuses_a_folder_that_holds_other_files_and_keeps_them(
        tmp_path, fake_book, capsys):
    folder = tmp_path / "mine"
    (folder / "data").mkdir(parents=True)
    (folder / "thesis.tex").write_text("months of work")
    (folder / "data" / "x.csv").write_text("1,2")
    line = refused(["book", "--notebooks", str(GOLDEN), "--output", str(folder)], capsys)
    assert "--output" in line and "data, thesis.tex" in line and "did not make" in line
    assert (folder / "thesis.tex").read_text() == "months of work"
    assert (folder / "data" / "x.csv").read_text() == "1,2"


@pytest.mark.parametrize("where", [".", "~"])
def test_the_book_refuses_the_working_folder_and_home(where, tmp_path, fake_book, monkeypatch,
                                                      capsys):
    (tmp_path / "notes.txt").write_text("mine")
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("HOME", str(tmp_path))
    line = refused(["book", "--notebooks", str(GOLDEN), "--output",
                    os.path.expanduser(where)], capsys)
    assert "notes.txt" in line and (tmp_path / "notes.txt").read_text() == "mine"


@pytest.mark.parametrize("folder", ["notebooks", "models/site", "crowdnav/site"])
def test_the_book_refuses_a_folder_among_the_sources(folder, fake_book, capsys):
    line = refused(["book", "--notebooks", str(GOLDEN), "--output", str(ROOT / folder)], capsys)
    assert "holds sources" in line
    assert not (ROOT / folder / "index.html").exists()


def test_the_book_refuses_a_link_or_a_file_as_its_folder(tmp_path, fake_book, capsys):
    (tmp_path / "site").mkdir()
    os.symlink(tmp_path / "site", tmp_path / "link")
    (tmp_path / "file").write_text("x")
    line = refused(["book", "--notebooks", str(GOLDEN), "--output", str(tmp_path / "link")],
                   capsys)
    assert "is a symbolic link" in line
    line = refused(["book", "--notebooks", str(GOLDEN), "--output", str(tmp_path / "file")],
                   capsys)
    assert "is a file" in line and (tmp_path / "file").read_text() == "x"


def test_the_book_replaces_its_own_build_and_an_empty_folder_only(tmp_path, fake_book):
    site = tmp_path / "site"
    site.mkdir()  # empty: nothing to lose
    assert book.build(GOLDEN, site) == site
    assert (site / outputs.MARKER).read_text().startswith(book.MAKER)
    (site / "stale-page.html").write_text("from an older build")
    book.build(GOLDEN, site)  # its own earlier build: replaced whole
    assert (site / "index.html").is_file() and not (site / "stale-page.html").exists()
    # No staging or old copy left beside it.
    assert sorted(p.name for p in tmp_path.iterdir()) == [".site.lock", "site"]
    (site / outputs.MARKER).write_text("someone else\n")
    with pytest.raises(ValueError, match="did not make"):
        book.build(GOLDEN, site)


def _notebooks(tmp_path, broken: dict) -> Path:
    folder = tmp_path / "nb"
    shutil.copytree(GOLDEN, folder, ignore=shutil.ignore_patterns("*.csv", "*.json"))
    for name, text in broken.items():
        (folder / name).write_text(text)
    return folder


def _failed_run() -> str:
    nb = json.loads((GOLDEN / "05_results.ipynb").read_text())
    code = [c for c in nb["cells"] if c["cell_type"] == "code"]
    code[3]["outputs"] = [{"output_type": "error", "ename": "ZeroDivisionError",
                           "evalue": "division by zero", "traceback": []}]
    return json.dumps(nb)


@pytest.mark.parametrize("text, said", [
    (_failed_run(), "its run stopped at code cell 4 (ZeroDivisionError: division by zero)"),
    ('{"metadata": {}, "nbformat": 4}', "not a notebook (it has no list of cells)"),
    ("[1, 2]", "not a notebook (it has no list of cells)"),
    ("not json {", "not a notebook (JSONDecodeError"),
])
def test_the_book_refuses_a_failed_run_or_a_file_that_is_not_a_notebook(
        text, said, tmp_path, fake_book, capsys):
    folder = _notebooks(tmp_path, {"05_results.ipynb": text})
    line = refused(["book", "--notebooks", str(folder), "--output", str(tmp_path / "site")],
                   capsys)
    assert f"{folder / '05_results.ipynb'}: {said}" in line
    assert not (tmp_path / "site").exists()


_BUILD = """
import sys
from pathlib import Path
sys.path[:0] = [{tests!r}, {root!r}]  # test_outputs, and the tests.helpers it imports
from test_outputs import fake_sphinx
from crowdnav import book, cli
book.subprocess = fake_sphinx(Path({log!r}), Path({release!r}))
sys.exit(cli.main(["book", "--notebooks", {golden!r}, "--output", {site!r}]))
"""


def test_two_book_builds_into_one_folder_take_turns(tmp_path):
    site, log, release = tmp_path / "site", tmp_path / "sphinx.log", tmp_path / "release"
    code = _BUILD.format(tests=str(ROOT / "tests"), root=str(ROOT), log=str(log),
                         release=str(release),
                         golden=str(GOLDEN), site=str(site))
    builds = [subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.DEVNULL,
                               stderr=subprocess.PIPE, text=True) for _ in range(2)]
    try:
        deadline = time.time() + 300
        while not (log.exists() and "start" in log.read_text()):  # one is building
            assert time.time() < deadline and all(b.poll() is None for b in builds)
            time.sleep(0.05)
        building = int(log.read_text().split()[1])
        waiting = next(b for b in builds if b.pid != building)
        # The other says so in one line, and waits (the first one still builds).
        assert waiting.stderr.readline().strip() == (
            f"--output {site}: another build is writing it; waiting for it to finish")
        assert log.read_text().split() == ["start", str(building)]
        release.write_text("")
        errors = [b.communicate(timeout=300)[1] for b in builds]
    finally:
        for b in builds:
            if b.poll() is None:
                b.kill()
    assert [b.returncode for b in builds] == [0, 0], errors
    assert "Traceback" not in "".join(errors)
    assert log.read_text().split() == ["start", str(building), "end", str(building),
                                       "start", str(waiting.pid), "end", str(waiting.pid)]
    assert (site / "index.html").read_text() == f"<p>built by {waiting.pid}</p>"
    assert sorted(p.name for p in tmp_path.iterdir()) == [".site.lock", "release", "site",
                                                          "sphinx.log"]


# ------------------------------------------------------------------ data that cannot be read

def test_an_annotation_file_that_is_a_link_loop_is_one_line(write_annotations, monkeypatch,
                                                            capsys):
    home = write_annotations({"000001.txt": "10 20 0\n12 22 20\n"})
    loop = home / "grand-central" / "Annotation" / "000002.txt"
    os.symlink(loop.name, loop)
    with pytest.raises(DataError, match="000002.txt: the annotation file cannot be read "
                       r"\(Too many levels of symbolic links\)"):
        load_grand_central(home)
    line = refused(["evaluate", "--data-home", str(home), "--no-verify", "--n", "1"], capsys)
    assert "000002.txt: the annotation file cannot be read" in line
    assert fetch.verify("grand-central", home)[-1].endswith(
        "000002.txt: the annotation file cannot be read (Too many levels of symbolic links)")


def test_fetch_force_refuses_a_folder_that_holds_files_of_the_users(tmp_path, monkeypatch,
                                                                    capsys):
    folder = tmp_path / "home" / "paper-episodes"
    (folder / "authors-grid").mkdir(parents=True)
    (folder / "gen_paths.npy").write_bytes(b"damaged")
    (folder / "authors-grid" / "draw_grid.ipynb").write_text("{}")
    monkeypatch.setattr(fetch, "_download", no_work)
    line = refused(["fetch", "--data-home", str(tmp_path / "home"), "--force",
                    "paper-episodes"], capsys)
    assert "authors-grid" in line and "--force replaces the folder whole" in line
    assert (folder / "authors-grid" / "draw_grid.ipynb").exists()


# -------------------------------------------------------------------------- arguments

@pytest.mark.parametrize("value", ["nan", "inf", "-inf", "0", "-1", "two"])
@pytest.mark.parametrize("robot", ["behavior-cnn", "ego-grid"])
def test_max_hours_must_be_finite_and_above_zero(robot, value, monkeypatch, capsys):
    monkeypatch.setattr(ppo, "train_seeds", no_work)
    monkeypatch.setattr(cnn_training, "train_behavior_cnn", no_work)
    line = refused(["train", robot, f"--max-hours={value}"], capsys)
    assert "argument --max-hours" in line and repr(value) in line


def test_max_hours_reaches_the_training_as_given_and_never_the_default_for_a_small_value(
        monkeypatch, capsys):
    seen = []

    def cnn(config, *args, **kwargs):
        seen.append(config.max_hours)
        raise KeyboardInterrupt  # stop after the first protocol

    monkeypatch.setattr(cnn_training, "train_behavior_cnn", cnn)
    monkeypatch.setattr(ppo, "train_seeds", lambda *a, max_hours, **k: seen.append(max_hours)
                        or {})
    for argv in (["train", "behavior-cnn", "--max-hours", "0.001"], ["train", "behavior-cnn"]):
        refused(argv, capsys, status=130)
    for argv in (["train", "ego-grid", "--max-hours", "0.001"], ["train", "ego-grid"]):
        assert cli.main(argv) == 0
    assert seen == [0.001, cnn_training.BehaviorCNNTraining.max_hours, 0.001, None]


def test_train_options_of_the_other_kind_of_model_are_refused(monkeypatch, capsys):
    monkeypatch.setattr(ppo, "train_seeds", no_work)
    line = refused(["train", "ego-grid", "--seed", "3"], capsys)
    assert "--seed applies to behavior-cnn only" in line
    line = refused(["train", "grid-sacadrl", "--protocol", "time split"], capsys)
    assert "--protocol applies to behavior-cnn only" in line


def test_radius_is_passed_on_without_a_note(monkeypatch, capsys):
    # The refusal of a radius for a predictor without one is the library's
    # (tests/test_arguments.py): the command adds no line of its own before it.
    monkeypatch.setattr(experiment, "load_scene", lambda *a: sys.exit(7))
    for predictor in ("perfect", "baseline"):
        with pytest.raises(SystemExit):
            cli.main(["evaluate", "--radius", "3", "--predictor", predictor])
        assert capsys.readouterr().err == ""


def test_fetch_force_with_check_is_said_to_do_nothing(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(fetch, "_download", no_work)
    assert cli.main(["fetch", "--check", "--force", "--data-home", str(tmp_path)]) == 1
    err = capsys.readouterr().err.strip()
    assert err == "crowdnav fetch: note: --force is ignored: --check only verifies what is there"


