"""Processor-seconds and wall seconds of every notebook cell of a ``crowdnav reproduce`` run.

    CROWDNAV_DATA=/path/to/data CROWDNAV_CACHE=/tmp/fresh python benchmarks/cells.py \
        --log cells.jsonl -- --smoke --no-fetch --output /tmp/run

runs ``crowdnav reproduce`` with the arguments after ``--``, the kernels started with an
IPython start-up file that logs each cell's processor time (the kernel's and its worker
processes') and wall time to ``--log``, one JSON line a cell; then prints, per notebook,
the cells over ``--above`` seconds and the totals, and the whole run's processor time
(the ``reproduce`` process and everything it started, background jobs included).
``python benchmarks/cells.py --log cells.jsonl`` prints the table of an earlier log.
"""

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HOOK = '''\
import json, os, time
import psutil

_me = psutil.Process()
_state = {}


def _cpu():
    times = _me.cpu_times()
    total = times.user + times.system + times.children_user + times.children_system
    for child in _me.children(recursive=True):  # the live workers (loky's)
        try:
            t = child.cpu_times()
            total += t.user + t.system
        except psutil.Error:
            pass
    return total


def _pre(info):
    _state.update(cpu=_cpu(), wall=time.perf_counter(),
                  src=((info.raw_cell or "").strip().splitlines() or [""])[0][:70])


def _post(result):
    if "cpu" in _state:
        with open(os.environ["CROWDNAV_CELL_LOG"], "a") as log:
            log.write(json.dumps({"pid": os.getpid(), "cpu": round(_cpu() - _state["cpu"], 2),
                                  "wall": round(time.perf_counter() - _state["wall"], 2),
                                  "src": _state["src"]}) + "\\n")


get_ipython().events.register("pre_run_cell", _pre)
get_ipython().events.register("post_run_cell", _post)
'''


def run(log: Path, arguments) -> float:
    """``crowdnav reproduce arguments`` with the hook; its processor seconds."""
    with tempfile.TemporaryDirectory(prefix="crowdnav-ipython-") as home:
        startup = Path(home) / "profile_default" / "startup"
        startup.mkdir(parents=True)
        (startup / "00-cell-times.py").write_text(HOOK)
        env = {**os.environ, "IPYTHONDIR": home, "CROWDNAV_CELL_LOG": str(log.absolute())}
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        start = time.perf_counter()
        command = "import sys; from crowdnav.cli import main; sys.exit(main())"
        subprocess.run([sys.executable, "-c", command, "reproduce", *arguments], env=env,
                       check=True)
        wall = time.perf_counter() - start
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    print(f"whole run: {wall:.0f} s wall, {cpu:.0f} processor-s (background jobs included)")
    return cpu


def table(log: Path, above: float) -> None:
    rows = [json.loads(line) for line in log.read_text().splitlines() if line.strip()]
    kernels = list(dict.fromkeys(r["pid"] for r in rows))  # one kernel per notebook, in order
    print("| notebook's kernel, in run order | cell (first line) | processor-s | wall s |")
    print("|---|---|---:|---:|")
    for number, pid in enumerate(kernels, start=1):
        cells = [r for r in rows if r["pid"] == pid]
        name = f"kernel {number}"  # the notebooks run one after the other, one kernel each
        for r in cells:
            if max(r["cpu"], r["wall"]) >= above:
                print(f"| {name} | `{r['src'][:60]}` | {r['cpu']:.0f} | {r['wall']:.0f} |")
        print(f"| {name} | **all cells** | {sum(r['cpu'] for r in cells):.0f} | "
              f"{sum(r['wall'] for r in cells):.0f} |")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--log", type=Path, required=True, help="JSON lines, one per cell")
    parser.add_argument("--above", type=float, default=5.0,
                        help="list cells of at least this many seconds")
    args, rest = parser.parse_known_args()
    rest = [a for a in rest if a != "--"]
    if rest:
        args.log.unlink(missing_ok=True)
        run(args.log, rest)
    table(args.log, args.above)


if __name__ == "__main__":
    main()
