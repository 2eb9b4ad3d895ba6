"""How long loading the Grand Central annotations takes: a full parse of the
12,684 files against a load from the parsed cache.

    CROWDNAV_DATA=/path/to/data python benchmarks/load.py [--repeat 5]

Prints a Markdown table (median of the repeats) and the cached/parse ratio.
"""

import argparse
import os
import platform
import statistics
import tempfile
import time

from crowdnav.data import load_grand_central


def timed(fn, repeat):
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times), min(times)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()
    os.environ["CROWDNAV_CACHE"] = tempfile.mkdtemp(prefix="crowdnav-bench-")

    rows = {
        "parse all files (no cache)": timed(lambda: load_grand_central(cache=False), args.repeat),
    }
    load_grand_central()  # writes the cache
    rows["load from cache (digest + npz)"] = timed(load_grand_central, args.repeat)
    rows["load from cache, everyone, no gap fill"] = timed(
        lambda: load_grand_central(min_length=1, fill_gaps="none"), args.repeat
    )

    python = platform.python_version()
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, Python {python}")
    print()
    print("| load | median (s) | best (s) |")
    print("|---|---:|---:|")
    for name, (median, best) in rows.items():
        print(f"| {name} | {median:.3f} | {best:.3f} |")
    parse = rows["parse all files (no cache)"][0]
    cached = rows["load from cache (digest + npz)"][0]
    ratio = cached / parse
    print(f"\ncached load takes {ratio:.2f} of a full parse ({1 / ratio:.1f}x faster)")


if __name__ == "__main__":
    main()
