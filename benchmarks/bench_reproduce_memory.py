"""Run a command and sample its process tree's memory: the peak of the sum and of one process.

``/usr/bin/time -v`` reports the largest single process; ``nimc reproduce`` on two
processes holds two at once. Usage (issue 32)::

    /usr/bin/time -v python benchmarks/bench_reproduce_memory.py nimc reproduce --out /tmp/r

Prints the wall time, the peak of the summed resident memory of the command and its
descendants, and the peak of one of them (sampled every 0.2 s, so a peak shorter than
that can be missed).
"""

from __future__ import annotations

import subprocess
import sys
import time

import psutil


def main(argv: list[str]) -> int:
    t0 = time.perf_counter()
    proc = subprocess.Popen(argv)
    root = psutil.Process(proc.pid)
    peak_sum = peak_one = 0
    while proc.poll() is None:
        rss = []
        try:
            tree = [root, *root.children(recursive=True)]
        except psutil.Error:
            tree = []
        for p in tree:
            try:
                rss.append(p.memory_info().rss)
            except psutil.Error:
                pass
        peak_sum = max(peak_sum, sum(rss))
        peak_one = max([peak_one, *rss])
        time.sleep(0.2)
    print(
        f"wall {time.perf_counter() - t0:.1f} s, peak RSS summed over the process tree "
        f"{peak_sum / 2**20:.0f} MB, of one process {peak_one / 2**20:.0f} MB "
        f"(exit code {proc.returncode})",
        file=sys.stderr,
    )
    return proc.returncode


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
