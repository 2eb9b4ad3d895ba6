"""Workers die with their parent, however it ends.

``crowdnav evaluate --n-jobs 2`` is stopped mid-evaluation, its two loky
workers at work, by SIGTERM (``timeout``, a CI runner), SIGINT (Ctrl-C),
SIGHUP (a closed terminal) or SIGKILL (the out-of-memory killer, which leaves
no chance to clean up): a few seconds later no process of it is left.  A
background job of ``crowdnav reproduce`` (which leads a process group of its
own) ends with its workers when the run is killed outright.  About 20 s per
signal on an idle machine."""

import os
import signal
import subprocess
import sys
import time
import uuid
from pathlib import Path

import pytest

from crowdnav import parallel

pytestmark = pytest.mark.skipif(not Path("/proc/self/environ").exists(),
                                reason="finds the processes through /proc")


def tagged(tag: str) -> dict[int, str]:
    """The live processes whose environment carries ``tag``, by pid: the
    command and everything it started (they inherit its environment)."""
    found = {}
    for environ in Path("/proc").glob("[0-9]*/environ"):
        try:
            if tag.encode() not in environ.read_bytes():
                continue
            state = (environ.parent / "stat").read_text().rsplit(") ", 1)[-1][:1]
            if state != "Z":  # a zombie has ended; only its parent's wait is missing
                cmdline = (environ.parent / "cmdline").read_bytes().replace(b"\0", b" ")
                found[int(environ.parent.name)] = cmdline[:120].decode(errors="replace")
        except (FileNotFoundError, PermissionError, ProcessLookupError):
            continue
    return found


def workers(found: dict[int, str]) -> list[int]:
    return [pid for pid, cmd in found.items() if "popen_loky" in cmd]


def gone_within(tag: str, seconds: float) -> dict[int, str]:
    """What is left of the tagged processes after at most ``seconds``."""
    deadline = time.time() + seconds
    while (left := tagged(tag)) and time.time() < deadline:
        time.sleep(0.1)
    return left


def kill_left(left) -> None:
    """A failed test leaves no process behind (all of them ones it started)."""
    for pid in left:
        try:
            os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:
            pass


_EVALUATE = """
import signal, sys
from crowdnav import cli
# As in a terminal: a test runner's workers may ignore SIGINT and SIGHUP, and a
# command keeps a signal its caller ignores ignored.
signal.signal(signal.SIGINT, signal.default_int_handler)
signal.signal(signal.SIGHUP, signal.SIG_DFL)
# 400 episodes: enough that the workers are still busy when the signal comes.
sys.exit(cli.main(["evaluate", "--n", "400", "--n-jobs", "2", "--quiet", "--no-verify"]))
"""

STATUS = {signal.SIGKILL: -signal.SIGKILL, signal.SIGTERM: 128 + signal.SIGTERM,
          signal.SIGINT: 130, signal.SIGHUP: 128 + signal.SIGHUP}
"""How each signal ends the command: stopped by it, not finished."""


def stop_mid_evaluation(code: str, signum, data_home, tmp_path) -> tuple[dict, int, dict]:
    """Run ``code`` (an evaluation on two workers) in a tagged process and send it
    ``signum`` once both workers are at work; returns the tagged processes just
    before the signal, the process's return code, and those left 5 s after it
    ended.  Its standard error is kept in ``tmp_path / "err"``."""
    tag = f"CROWDNAV_WORKER_TEST={uuid.uuid4().hex}"
    env = {**os.environ, "CROWDNAV_DATA": str(data_home), tag.split("=")[0]: tag.split("=")[1]}
    with open(tmp_path / "out", "w") as out, open(tmp_path / "err", "w") as err:
        run = subprocess.Popen([sys.executable, "-c", code], env=env, cwd=tmp_path,
                               stdout=out, stderr=err, stdin=subprocess.DEVNULL)
    left = {}
    try:
        deadline = time.time() + 180
        while len(workers(tagged(tag))) < 2:  # both workers have started
            assert time.time() < deadline and run.poll() is None, (tmp_path / "err").read_text()
            time.sleep(0.1)
        time.sleep(1.0)  # and are at work on their episodes
        started = tagged(tag)
        assert run.poll() is None, "the evaluation ended before the signal"
        run.send_signal(signum)
        run.wait(timeout=60)
        left = gone_within(tag, 5.0)
    finally:
        if run.poll() is None:
            run.kill()
        kill_left(left)
    return started, run.returncode, left


@pytest.mark.parametrize("signum", [signal.SIGKILL, signal.SIGTERM, signal.SIGINT,
                                    signal.SIGHUP], ids=lambda s: signal.Signals(s).name)
def test_evaluate_with_two_workers_leaves_no_process_however_it_is_stopped(
        signum, real_data_home, tmp_path):
    started, returncode, left = stop_mid_evaluation(_EVALUATE, signum, real_data_home, tmp_path)
    assert len(workers(started)) >= 2, started
    assert returncode == STATUS[signum], (tmp_path / "err").read_text()
    assert left == {}, f"left running 5 s after {signal.Signals(signum).name}: {left}"
    said = (tmp_path / "err").read_text()
    assert "Traceback" not in said, said
    if signum != signal.SIGKILL:  # a command that could say why it stopped says it in one line
        assert said.strip().splitlines()[-1] in ("crowdnav evaluate: interrupted",
                                                 f"crowdnav evaluate: stopped "
                                                 f"({signal.Signals(signum).name})")


_RUN = """
import subprocess, sys, time
from crowdnav import reproduce
# A background job that starts a worker of its own, as loky does, then works.
job = reproduce._start_background(
    "import subprocess, sys, time\\n"
    "subprocess.Popen([sys.executable, '-c', 'import time; time.sleep(120)'])\\n"
    "time.sleep(120)\\n", __import__("pathlib").Path(sys.argv[1]), "redone")
print(job[0].pid, flush=True)
time.sleep(120)
"""


def test_a_background_job_and_its_workers_end_when_the_run_is_killed_outright(tmp_path):
    tag = f"CROWDNAV_JOB_TEST={uuid.uuid4().hex}"
    env = {**os.environ, tag.split("=")[0]: tag.split("=")[1]}
    run = subprocess.Popen([sys.executable, "-c", _RUN, str(tmp_path / "job.log")], env=env,
                           stdout=subprocess.PIPE, text=True)
    left = {}
    try:
        job = int(run.stdout.readline())
        deadline = time.time() + 60
        while len(tagged(tag)) < 3:  # the run, its job, the job's worker
            assert time.time() < deadline, (tagged(tag), (tmp_path / "job.log").read_text())
            time.sleep(0.1)
        started = tagged(tag)
        run.kill()  # SIGKILL: the run cleans up nothing
        run.wait(timeout=30)
        left = gone_within(tag, 5.0)
    finally:
        if run.poll() is None:
            run.kill()
        kill_left(left)
    assert job in started and len(started) >= 3, started
    assert left == {}, f"left running 5 s after the run was killed: {left}"


def test_a_process_watching_a_parent_that_already_ended_ends_at_once():
    code = ("import os, time\nfrom crowdnav import parallel\n"
            "parallel.die_with_parent(os.getppid() + 10**6)\ntime.sleep(30)\n")
    start = time.time()
    done = subprocess.run([sys.executable, "-c", code], timeout=60)
    assert done.returncode == -signal.SIGKILL and time.time() - start < 30


def test_local_workers_watch_the_process_that_asked_for_them():
    with parallel.use():
        from joblib.parallel import get_active_backend

        backend, _ = get_active_backend()
        assert backend.backend_kwargs == {"initializer": parallel.die_with_parent,
                                          "initargs": (os.getpid(),)}


_LIBRARY = """
from crowdnav import experiment
from crowdnav.evaluate import evaluate
from crowdnav.policies import DStarLitePolicy
# The library called directly, without crowdnav.parallel.use(): joblib's default
# local pool, which evaluate itself must make watch this process.
scene = experiment.load_scene()
episodes = experiment.episodes_by_name("held-out", scene, 400, 0, None, progress=False)
evaluate(DStarLitePolicy(experiment.make_predictor("constant-velocity", scene)), scene,
         episodes, n_jobs=2, progress=False)
"""


def test_evaluate_called_from_python_leaves_no_worker_when_killed(real_data_home, tmp_path):
    started, returncode, left = stop_mid_evaluation(_LIBRARY, signal.SIGKILL, real_data_home,
                                                    tmp_path)
    assert len(workers(started)) >= 2, started
    assert returncode == -signal.SIGKILL, (tmp_path / "err").read_text()
    assert left == {}, f"left running 5 s after SIGKILL: {left}"
