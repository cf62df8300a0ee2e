"""One `pbgrid bench` suite as a script: the same runner, the source tree's results folder.

A full run writes benchmarks/results/bench/SUITE.json (committed; benchmarks/make_docs.py
writes the docs from it), --quick writes benchmarks/results/quick/bench/ (not committed).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from pbgrid.bench.runner import add_arguments, main as run

RESULTS = Path(__file__).resolve().parent / "results"


def script(suite: str, doc: str) -> int:
    parser = argparse.ArgumentParser(description=doc.splitlines()[0])
    add_arguments(parser)
    args = parser.parse_args(sys.argv[1:] + ["--suite", suite])
    if "--out" not in sys.argv[1:]:
        args.out = RESULTS / ("quick" if args.quick or args.tiny else "") / "bench"
    return run(args)
