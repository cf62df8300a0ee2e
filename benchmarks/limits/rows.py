"""The inputs that went wrong at the edges, rerun on the command line: exit status, the
first line of output, wall time and peak memory of each, in its own process.

    python benchmarks/limits/rows.py
"""

from __future__ import annotations

import json
import subprocess
import sys
import time

ROWS = [
    "--length 1e6 --gap 1 --potential 4",
    "--length 1e9 --gap 1 --potential 4",
    "--length 10 --gap 1e6 --potential 4 --json",
    "--length 10 --gap 1000 --potential 4 --json",
    "--length 10 --gap 1 --potential 100 --spacing 0.125",
    "--length 10 --gap 1 --potential 40",
    "--length 10 --gap 1 --potential 20",
    "--length 10 --gap 50 --potential 4 --json",
    "--length 0.01 --gap 1 --potential 4",
    "--length 0.1 --gap 1 --potential 4",
    "--length 10 --gap 1 --angle 30 --potential 0 --json",
]


WRAPPER = ("import resource, sys\n"
           "from pbgrid.cli import main\n"
           "code = main(sys.argv[1:])\n"
           "print('RSS_KB', resource.getrusage(resource.RUSAGE_SELF).ru_maxrss, file=sys.stderr)\n"
           "sys.exit(code)\n")


def main():
    for row in ROWS:
        start = time.perf_counter()
        r = subprocess.run([sys.executable, "-c", WRAPPER, "force", *row.split()],
                           capture_output=True, text=True)
        seconds = time.perf_counter() - start
        err = [line for line in r.stderr.splitlines() if not line.startswith("RSS_KB")]
        rss = [int(line.split()[1]) for line in r.stderr.splitlines() if line.startswith("RSS_KB")]
        text = (r.stdout.strip().splitlines() or err)
        print(json.dumps({"args": row, "exit": r.returncode, "seconds": round(seconds, 2),
                          "rss_MB": round(rss[0] / 1024) if rss else None,
                          "out": text[0][:300] if text else ""}), flush=True)


if __name__ == "__main__":
    main()
