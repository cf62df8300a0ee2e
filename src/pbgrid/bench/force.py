"""The force suite: `pbgrid.compute_force` at its default accuracy, and the cost of table entries.

Cases (constant potential u0 4): typical ones, where a table spends most entries
(L 10, D 1 at 0, 30 and 90 degrees), and hard ones (small gap, long plates, both);
seconds (best and median of the runs), the relative error estimate, the finest grid and
whether the accuracy was met (compute_force warns when not).

The entry-cost sample (`pbgrid.bench.sample`) times compute_force on entries spread over
a default table's range, one numba thread each (a table build runs one entry per core):
mean, median and worst seconds per surface kind. The full run takes every third entry
of the sample (20 of 60, both kinds), --quick three cheap constant-potential ones.
"""

from __future__ import annotations

import statistics
import warnings

from . import sample as S
from .harness import OtherLoad, error_record, measure

__all__ = ["run"]

U0 = 4.0
TYPICAL = [("L10 D1 a0", 10.0, 1.0, 0.0, U0), ("L10 D1 a30", 10.0, 1.0, 30.0, U0),
           ("L10 D1 a90", 10.0, 1.0, 90.0, U0)]
HARD = [("L10 D0.1 a0", 10.0, 0.1, 0.0, U0), ("L50 D1 a0", 50.0, 1.0, 0.0, U0),
        ("L50 D0.1 a90", 50.0, 0.1, 90.0, U0)]
# level -> (typical, hard, repeats, repeat budget s, sample indices, compute_force
# options). The tests' tiny level starts the ladder on a coarse grid (finest 1/16) so
# that it stays a smoke test; the others use compute_force's defaults.
PLAN = {
    "tiny": ([("L2 D1 a30", 2.0, 1.0, 30.0, 2.0)], [("L2 D0.25 a0", 2.0, 0.25, 0.0, 2.0)],
             1, 0.0, (23,), {"accuracy": 5e-2, "spacing": 0.5}),
    "quick": ([TYPICAL[1]], [HARD[0]], 1, 0.0, (6, 21, 23), {}),
    "full": (TYPICAL, HARD, 3, 15.0, tuple(range(0, 60, 3)), {}),
}
ACCURACY = 1e-3                  # compute_force's default


def _compute(pair, surface, **options):
    """compute_force and the accuracy shortfall it warned about (None if met)."""
    import pbgrid

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        force = pbgrid.compute_force(pair, surface, **options)
    short = [str(w.message) for w in caught if issubclass(w.category, RuntimeWarning)]
    return force, (short[0] if short else None)


def _force_fields(force, shortfall) -> dict:
    return {"F_total": force.total, "error_estimate": force.error_estimate,
            "error_estimate_relative": force.error_estimate / abs(force.total)
            if force.total else None,
            "spacing": force.spacing, "unknowns": force.unknowns,
            "accuracy_met": shortfall is None, "warning": shortfall}


def run_case(name, kind, length, gap, angle, u0, repeats, budget, options) -> dict:
    import pbgrid

    pair, surface = pbgrid.PlatePair(length, gap, angle), pbgrid.ConstantPotential(u0)
    rec = {"name": name, "kind": kind, "length": length, "gap": gap, "angle": angle,
           "u0": u0, "accuracy": options.get("accuracy", ACCURACY), "options": options}
    try:
        t = measure(lambda: _compute(pair, surface, **options), repeats, warmup=0,
                    budget=budget)
    except Exception as exc:  # noqa: BLE001 - a failed case is reported, not fatal
        return {**rec, **error_record(exc)}
    return {**rec, **t.record(), **_force_fields(*t.value)}


def run_entry(entry: dict, options: dict) -> dict:
    pair, surface = S.inputs(entry)
    rec = {"index": entry["index"], "label": S.label(entry), "kind": entry["kind"],
           "thickness": entry["thickness"]}
    try:
        t = measure(lambda: _compute(pair, surface, **options), 1, warmup=0)
    except Exception as exc:  # noqa: BLE001
        return {**rec, **error_record(exc)}
    return {**rec, "seconds": t.best, "cpu_seconds": t.cpu_seconds[0],
            "other_cores": t.other_cores, **_force_fields(*t.value)}


def summary(rows: list[dict]) -> dict:
    """Mean, median and worst seconds (wall and CPU) and nodes of the entries that ran."""
    ok = [r for r in rows if "error" not in r]
    out = {"entries": len(rows), "failed": len(rows) - len(ok)}
    if not ok:
        return out
    sec, cpu = [r["seconds"] for r in ok], [r["cpu_seconds"] for r in ok]
    nodes = [r["unknowns"] for r in ok]
    out.update({"seconds_mean": statistics.fmean(sec), "seconds_median": statistics.median(sec),
                "seconds_worst": max(sec), "cpu_seconds_mean": statistics.fmean(cpu),
                "cpu_seconds_median": statistics.median(cpu), "cpu_seconds_worst": max(cpu),
                "nodes_mean": statistics.fmean(nodes), "nodes_median": statistics.median(nodes),
                "nodes_worst": max(nodes),
                "accuracy_not_met": sum(not r["accuracy_met"] for r in ok),
                "worst_entry": max(ok, key=lambda r: r["seconds"])["label"]})
    return out


def run(level: str) -> dict:
    import numba
    import pbgrid

    typical, hard, repeats, budget, indices, options = PLAN[level]
    entries = S.sample()
    # The first calls compile or load the kernels of every surface kind to be timed; one
    # small loose compute_force each, timed apart from everything below.
    warm_inputs = [(pbgrid.PlatePair(2.0, 1.0, 30.0), pbgrid.ConstantPotential(2.0))]
    if any(entries[k]["kind"] == "charge" for k in indices):
        warm_inputs += [(pbgrid.PlatePair(2.0, 1.0, 30.0, t), pbgrid.ConstantCharge(2.0))
                        for t in (0.0, 0.2)]
    with OtherLoad() as load:
        t = measure(lambda: [_compute(p, s, **{**options, "accuracy": 5e-2})
                             for p, s in warm_inputs], repeats=1, warmup=0)
    warm = {"seconds": t.best, "other_cores": load.cores,
            "what": "compile or cache load, plus one loose compute_force per surface kind"}
    cases = [run_case(*c[:1], "typical", *c[1:], repeats, budget, options) for c in typical]
    cases += [run_case(*c[:1], "hard", *c[1:], repeats, budget, options) for c in hard]
    before = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        rows = [run_entry(entries[k], options) for k in indices]
    finally:
        numba.set_num_threads(before)
    by_kind = {kind: summary([r for r in rows if r["kind"] == kind])
               for kind in ("potential", "charge") if any(r["kind"] == kind for r in rows)}
    return {"accuracy": options.get("accuracy", ACCURACY), "options": options,
            "warmup": warm, "repeats": repeats, "cases": cases,
            "entries": {"seed": S.SEED, "sample_size": len(entries), "indices": list(indices),
                        "options": options, "numba_threads": 1, "rows": rows,
                        "summary": {"all": summary(rows), **by_kind}}}
