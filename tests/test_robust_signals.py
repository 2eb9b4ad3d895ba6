"""``crowdnav reproduce --smoke`` stopped with SIGTERM (as ``timeout`` or a CI
runner stops it) leaves no process of it running: not its kernels, not the
Grid-SA-CADRL training or the authors' loop it starts in the background, not
their workers.  About 15 s: the run is stopped a few seconds after its first
kernel has started, from a clean model cache so that both background jobs are
at work."""

import inspect
import os
import signal
import subprocess
import sys
import time
import uuid
from pathlib import Path

import pandas as pd
import pytest

from crowdnav import cache, reproduce

pytestmark = pytest.mark.skipif(not Path("/proc/self/environ").exists(),
                                reason="finds the run's processes through /proc")


def tagged(tag: str) -> list[str]:
    """The processes whose environment carries ``tag``: the run and all it started."""
    found = []
    for environ in Path("/proc").glob("[0-9]*/environ"):
        try:
            if tag.encode() in environ.read_bytes():
                cmdline = (environ.parent / "cmdline").read_bytes().replace(b"\0", b" ")
                state = (environ.parent / "stat").read_text().split(") ")[-1][:1]
                if state != "Z":  # a zombie has ended; only its parent's wait is missing
                    found.append(f"{environ.parent.name} {cmdline[:100].decode(errors='replace')}")
        except (FileNotFoundError, PermissionError, ProcessLookupError):
            continue
    return found


def test_sigterm_mid_run_leaves_no_process_of_the_run(real_data_home, tmp_path,
                                                      monkeypatch):
    tag = f"CROWDNAV_SIGTERM_TEST={uuid.uuid4().hex}"
    env = {**os.environ, "CROWDNAV_DATA": str(real_data_home),
           "CROWDNAV_CACHE": str(tmp_path / "cache"), tag.split("=")[0]: tag.split("=")[1]}
    env.pop("CROWDNAV_MODELS", None)
    # Where reproduction loads pinned models unless told to train, training is
    # what starts the Grid-SA-CADRL job in the background.
    retrain = ["--retrain"] if "retrain" in inspect.signature(reproduce.run).parameters else []
    run = subprocess.Popen(
        [sys.executable, "-m", "crowdnav.cli", "reproduce", "--smoke", "--no-fetch", *retrain,
         "--output", str(tmp_path / "out"), "--figures", str(tmp_path / "fig")],
        env=env, cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        # Mid-run: a notebook's kernel is up beside the run and its two background
        # jobs, and all have been at work for a few seconds.
        deadline = time.time() + 90
        while time.time() < deadline and run.poll() is None:
            started = tagged(tag)
            if len(started) >= 4 and any("ipykernel" in p for p in started):
                break
            time.sleep(0.2)
        time.sleep(3)
        assert run.poll() is None, run.communicate()
        started = tagged(tag)
        run.send_signal(signal.SIGTERM)
        out, err = run.communicate(timeout=60)
    finally:
        if run.poll() is None:
            run.kill()
    assert len(started) >= 3, started  # the run, its two background jobs (and a kernel)
    assert (tmp_path / "out" / "authors_loops.log").exists()  # the logs too, not in the checkout
    assert "training Grid-SA-CADRL in the background" in out
    assert run.returncode == 128 + signal.SIGTERM, err
    assert err.strip().splitlines()[-1] == "crowdnav reproduce: stopped (SIGTERM)"
    # The kernels are killed before papermill's graceful shutdown, which would
    # make a kernel busy with a cell print ZMQ's traceback.
    assert "Traceback" not in err, err
    deadline = time.time() + 10
    while (left := tagged(tag)) and time.time() < deadline:
        time.sleep(0.2)
    assert left == [], left
    # Nothing half-written where a later run would take it for finished: every
    # model-cache file under its final name loads.
    import torch  # heavy: only for this check

    models = tmp_path / "cache" / "models"
    # The run's cache: what it wrote, this process reads (pickles only from there).
    monkeypatch.setenv("CROWDNAV_CACHE", str(tmp_path / "cache"))
    for path in models.glob("*") if models.exists() else []:
        if path.suffix == ".pt":
            torch.load(path, weights_only=False)
        elif path.suffix == ".pkl":
            cache.load_pickle(path)
        elif path.suffix == ".csv":
            pd.read_csv(path)
