"""The inputs that went wrong at the edges, rerun on the command line: exit status, the
first line of output (the JSON record, the table's first line or the error), wall time
and peak RSS of each, in its own process (so each includes the interpreter's start and
numba's cache load, about 2 s on an idle machine).

    python benchmarks/limits/rows.py
"""

from __future__ import annotations

import json
import subprocess
import sys
import time

ROWS = [
    "force --length 1e6 --gap 1 --potential 4",
    "force --length 1e9 --gap 1 --potential 4",
    "force --length 10 --gap 1e6 --potential 4 --json",
    "force --length 10 --gap 1000 --potential 4 --json",
    "force --length 10 --gap 1 --potential 100 --spacing 0.125",
    "force --length 10 --gap 1 --potential 40",
    "force --length 10 --gap 1 --potential 60",
    "force --length 10 --gap 1 --potential 100",
    "force --length 10 --gap 1 --potential 20",
    "force --length 10 --gap 1 --potential 10 --angle 30 --json",
    "force --length 10 --gap 50 --potential 4 --json",
    "force --length 0.01 --gap 1 --potential 4",
    "force --length 0.1 --gap 1 --potential 4",
    "force --length 0.5 --gap 1 --potential 4 --json",
    "force --length 10 --gap 1 --angle 30 --potential 0 --json",
    "force --length 10 --gap 1 --potential 4 --plot {tmp}/force.png --json",
    "bench --quick --out {tmp}",
]


WRAPPER = ("import resource, sys\n"
           "from pbgrid.cli import main\n"
           "code = main(sys.argv[1:])\n"
           "print('RSS_KB', resource.getrusage(resource.RUSAGE_SELF).ru_maxrss, file=sys.stderr)\n"
           "sys.exit(code)\n")


def main():
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        for row in ROWS:
            args = row.format(tmp=tmp).split()
            start = time.perf_counter()
            r = subprocess.run([sys.executable, "-c", WRAPPER, *args], capture_output=True,
                               text=True)
            seconds = time.perf_counter() - start
            lines = r.stderr.splitlines()
            err = [line for line in lines if not line.startswith("RSS_KB")]
            rss = [int(line.split()[1]) for line in lines if line.startswith("RSS_KB")]
            text = r.stdout.strip().splitlines() or err
            print(json.dumps({"args": row, "exit": r.returncode, "seconds": round(seconds, 2),
                              "rss_MB": round(rss[0] / 1024) if rss else None,
                              "out": text[0][:300] if text else ""}), flush=True)


if __name__ == "__main__":
    main()
