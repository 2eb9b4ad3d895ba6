"""The real download paths, served offline: the annotations from a local
git repository (file://) and the single files from an HTTP server on
127.0.0.1, both built from the full data home."""

import functools
import http.server
import shutil
import socket
import subprocess
import threading
from pathlib import Path

import pytest

from crowdnav import cli, fetch
from crowdnav.data import DataError


def _git(*args, cwd):
    subprocess.run(["git", *args], cwd=cwd, check=True, capture_output=True)


@pytest.fixture(scope="session")
def mirror(real_data_home, tmp_path_factory):
    """A git repository laid out like OpenTraj and a web root laid out like
    the raw-file URLs, both with the pinned bytes."""
    root = tmp_path_factory.mktemp("mirror")
    repo = root / "OpenTraj"
    shutil.copytree(real_data_home / "grand-central", repo / "datasets" / "GC")
    _git("init", "-q", cwd=repo)
    _git("add", "-A", cwd=repo)
    _git("-c", "user.name=t", "-c", "user.email=t@t", "commit", "-qm", "GC", cwd=repo)
    _git("config", "uploadpack.allowFilter", "true", cwd=repo)
    _git("config", "uploadpack.allowAnySHA1InWant", "true", cwd=repo)
    commit = subprocess.run(["git", "rev-parse", "HEAD"], cwd=repo, capture_output=True,
                            text=True, check=True).stdout.strip()
    web = root / "web"
    for name in ("cadrl_ros", "paper-episodes"):
        shutil.copytree(real_data_home / name, web / name)
    for p in web.rglob("*"):
        p.chmod(0o755 if p.is_dir() else 0o644)
    return {"repo": repo, "commit": commit, "web": web}


@pytest.fixture
def serve():
    """Start an HTTP server on 127.0.0.1 for a folder; returns its base URL."""
    servers = []

    def start(folder) -> str:
        handler = functools.partial(_QuietHandler, directory=str(folder))
        server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
        threading.Thread(target=server.serve_forever, daemon=True).start()
        servers.append(server)
        return f"http://127.0.0.1:{server.server_address[1]}/"

    yield start
    for server in servers:
        server.shutdown()
        server.server_close()


@pytest.fixture
def http_root(mirror, serve):
    return serve(mirror["web"])


class _QuietHandler(http.server.SimpleHTTPRequestHandler):
    def log_message(self, *args):
        pass


def _sources(mirror, base):
    return {
        "grand-central": fetch.GitSource(mirror["repo"].as_uri(), mirror["commit"], "datasets/GC"),
        "cadrl_ros": fetch.FileSource(f"{base}cadrl_ros/"),
        "paper-episodes": fetch.FileSource(f"{base}paper-episodes/"),
    }


def _closed_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _leftovers(home: Path):
    return [p.name for p in home.iterdir() if p.name.startswith(".")] if home.exists() else []


def test_fetch_all_from_local_servers_verifies_everything(mirror, http_root, tmp_path):
    home = tmp_path / "home"
    folders = fetch.fetch(None, home, sources=_sources(mirror, http_root), progress=False)
    assert [f.name for f in folders] == ["grand-central", "cadrl_ros", "paper-episodes"]
    assert fetch.status(home) == {name: [] for name in fetch.DATASETS}
    assert len(list((home / "grand-central" / "Annotation").glob("*.txt"))) == 12684
    assert _leftovers(home) == []
    # A second call finds everything verified and downloads nothing.
    assert fetch.fetch(None, home, sources={}, progress=False) == folders


def test_checksum_mismatch_names_the_data_set_and_leaves_nothing(serve, tmp_path):
    web = tmp_path / "web" / "paper-episodes"
    web.mkdir(parents=True)
    (web / "gen_paths.npy").write_bytes(b"not the authors' episodes")
    home = tmp_path / "home"
    source = fetch.FileSource(serve(tmp_path / "web") + "paper-episodes/")
    with pytest.raises(DataError) as err:
        fetch.fetch(["paper-episodes"], home, sources={"paper-episodes": source}, progress=False)
    message = str(err.value)
    assert "paper-episodes" in message and source.base_url in message
    assert "CROWDNAV_DATA" in message and "hash" in message.lower()
    assert not (home / "paper-episodes").exists()
    assert _leftovers(home) == []


def test_offline_http_fails_clearly(tmp_path):
    home = tmp_path / "home"
    source = fetch.FileSource(f"http://127.0.0.1:{_closed_port()}/cadrl_ros/")
    with pytest.raises(DataError, match=r"Could not fetch cadrl_ros .* from http://127\.0\.0\.1"):
        fetch.fetch(["cadrl_ros"], home, sources={"cadrl_ros": source}, progress=False)
    assert not (home / "cadrl_ros").exists() and _leftovers(home) == []


def test_wrong_git_tree_is_rejected(mirror, tmp_path):
    repo = tmp_path / "other"
    shutil.copytree(mirror["repo"] / "datasets", repo / "datasets")
    (repo / "datasets" / "GC" / "Annotation" / "000001.txt").write_text("1 1 0\n")
    _git("init", "-q", cwd=repo)
    _git("add", "-A", cwd=repo)
    _git("-c", "user.name=t", "-c", "user.email=t@t", "commit", "-qm", "x", cwd=repo)
    commit = subprocess.run(["git", "rev-parse", "HEAD"], cwd=repo, capture_output=True,
                            text=True, check=True).stdout.strip()
    home = tmp_path / "home"
    source = fetch.GitSource(repo.as_uri(), commit, "datasets/GC")
    with pytest.raises(DataError, match="grand-central.*git tree of Annotation"):
        fetch.fetch(["grand-central"], home, sources={"grand-central": source}, progress=False)
    assert not (home / "grand-central").exists() and _leftovers(home) == []


def test_a_corrupt_copy_is_kept_unless_forced(mirror, http_root, tmp_path):
    home = tmp_path / "home"
    sources = _sources(mirror, http_root)
    fetch.fetch(["paper-episodes"], home, sources=sources, progress=False)
    target = home / "paper-episodes" / "gen_paths.npy"
    target.write_bytes(b"edited by hand")
    with pytest.raises(DataError, match="does not verify.*--force paper-episodes"):
        fetch.fetch(["paper-episodes"], home, sources=sources, progress=False)
    assert target.read_bytes() == b"edited by hand"
    fetch.fetch(["paper-episodes"], home, sources=sources, force=True, progress=False)
    assert fetch.verify("paper-episodes", home) == []


def test_unknown_name_is_refused(tmp_path):
    with pytest.raises(ValueError, match="unknown data set.*known: grand-central"):
        fetch.fetch(["grand-centrall"], tmp_path)


@pytest.mark.parametrize("name", ["grand-central", "paper-episodes"])
def test_cli_fetch_without_network_fails_clearly(name, tmp_path, monkeypatch, capsys):
    # Every request goes to a proxy port where nothing listens: no network.
    proxy = f"http://127.0.0.1:{_closed_port()}"
    for var in ("HTTPS_PROXY", "https_proxy", "HTTP_PROXY", "http_proxy", "ALL_PROXY"):
        monkeypatch.setenv(var, proxy)
    monkeypatch.delenv("NO_PROXY", raising=False)
    monkeypatch.delenv("no_proxy", raising=False)
    code = cli.main(["--data-home", str(tmp_path / "home"), "fetch", "--quiet", name])
    err = capsys.readouterr().err
    assert code == 2
    assert f"Could not fetch {name}" in err and "github" in err and "CROWDNAV_DATA" in err
    assert not (tmp_path / "home" / name).exists() and _leftovers(tmp_path / "home") == []


def test_cli_check_reports_each_data_set(real_data_home, capsys):
    assert cli.main(["--data-home", str(real_data_home), "fetch", "--check"]) == 0
    out = capsys.readouterr().out
    assert out.splitlines() == [f"{name}: ok" for name in fetch.DATASETS]
