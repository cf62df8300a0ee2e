"""The readable outputs of a benchmark run: Markdown tables and PNG plots from the records.

`sections` is shared with benchmarks/make_docs.py, which writes docs/performance.md from
the committed JSON with it, so the docs and ``summary.md`` say the same.
"""

from __future__ import annotations

import math

__all__ = ["summary", "sections", "plots", "machine", "num", "seconds"]

LABELS = {"fas": "FAS", "fas_1thread": "FAS 1 thread", "sor": "SOR",
          "newton_direct": "Newton + SuperLU", "newton_amg": "Newton + pyamg"}


def num(x, digits=3) -> str:
    """x to ``digits`` significant figures, plain or scientific as fits; "-" if missing."""
    if not isinstance(x, (int, float)) or isinstance(x, bool) or not math.isfinite(x):
        return "-"
    if x == 0:
        return "0"
    if 1e-3 <= abs(x) < 1e5:
        decimals = max(0, digits - 1 - math.floor(math.log10(abs(x))))
        return f"{x:.{decimals}f}"
    return f"{x:.{digits - 1}e}".replace("e-0", "e-").replace("e+0", "e")


def seconds(x) -> str:
    if not isinstance(x, (int, float)) or isinstance(x, bool):
        return "-"
    return f"{x:.3f} s" if x < 1 else f"{x:.2f} s" if x < 10 else f"{x:.1f} s"


def spacing(h) -> str:
    if not isinstance(h, (int, float)) or h <= 0:
        return "-"
    n = 1.0 / h
    return f"1/{round(n)}" if abs(n - round(n)) < 1e-6 else f"1/{n:.2f}"


def table(header, rows) -> list[str]:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    return lines + ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]


def machine(env: dict) -> str:
    """One sentence naming the machine and software of a record's ``environment``."""
    layer = env.get("numba_threading_layer")
    threads = env.get("numba_num_threads")
    commit = (env.get("git_commit") or "")[:10]
    return (f"{env.get('cpu_model') or 'unknown CPU'}, {env.get('cpu_count')} cores"
            f" ({env.get('hostname') or 'unnamed host'}); numba {env.get('numba')}"
            + (f" ({layer} threading layer)" if layer else "")
            + f", {threads} thread{'s' if threads != 1 else ''}; numpy {env.get('numpy')}, "
            f"Python {env.get('python')}; pbgrid {env.get('pbgrid')}"
            + (f" at commit {commit}" if commit else "")
            + f"; {str(env.get('date', '?'))[:16].replace('T', ' ')} UTC")


def load_line(rec: dict) -> str:
    load = rec.get("load", {})
    start, end = load.get("load_average_start"), load.get("load_average_end")
    parts = [f"{rec['wall_seconds']:.0f} s"]
    if start and end:
        parts.append(f"load average {start[0]:g} at the start, {end[0]:g} at the end")
    if isinstance(load.get("other_cores"), (int, float)):
        parts.append(f"other processes kept {load['other_cores']:.1f} CPUs busy on average")
    return "Run: " + ", ".join(parts) + "."


def _best(rec) -> str:
    if "skipped" in rec:
        return "(skipped)"
    if "error" in rec:
        return "(failed)"
    mark = "*" if rec.get("disturbed") else ""
    return f"{seconds(rec['best_seconds'])}{mark}"


def _solver(r) -> list[str]:
    case = r["case"]
    methods = r["methods"]
    out = [f"PlatePair({case['length']:g}, {case['gap']:g}), ConstantPotential({case['u0']:g}), "
           "one solve to the default tolerance on each grid; best of up to "
           f"{r['repeats']} runs (numba {r['threads']} threads unless marked 1 thread; the "
           "Newton baselines are single-threaded and stop at the residual FAS reached).", ""]
    out += table(["spacing", "unknowns"] + [LABELS[m] for m in methods],
                 [[spacing(s["spacing"]), f"{s.get('unknowns', 0):,}"]
                  + [_best(s["methods"][m]) for m in methods] for s in r["sizes"]])
    out += ["", "Per unknown, iterations (V-cycles, sweeps, Newton steps) and the force's "
            "relative difference from the finest FAS solution:", ""]
    rows = []
    for s in r["sizes"]:
        fas = s["methods"].get("fas", {})
        its = "/".join(str(s["methods"][m].get("iterations", "-")) for m in methods)
        rows.append([spacing(s["spacing"]), num(fas.get("seconds_per_unknown", 0) * 1e6, 3),
                     its, num(fas.get("force_error_vs_finest"), 2),
                     num(s["ratios"].get("newton_direct/fas_1thread"), 3),
                     num(s["ratios"].get("newton_amg/fas_1thread"), 3),
                     num(s["ratios"].get("sor/fas"), 3)])
    out += table(["spacing", "FAS us/unknown", "iterations " + "/".join(LABELS[m] for m in methods),
                  "force error", "Newton+SuperLU / FAS 1t", "Newton+pyamg / FAS 1t",
                  "SOR / FAS"], rows)
    fits = r["fits"]
    out += ["", "Time against unknowns N (log-log slope): " + ", ".join(
        f"{LABELS[m]} N^{num(fits.get(m), 3)}" for m in methods if fits.get(m) is not None)
        + ". First-call (compile or cache load) seconds, not in the times: " + ", ".join(
        f"{LABELS[m]} {seconds(v)}" for m, v in r["compile_seconds"].items()) + "."]
    return out + [f"- {n}" for n in r.get("notes", [])]


def _force(r) -> list[str]:
    out = ["`compute_force(pair, ConstantPotential(u0))` at "
           + ("its default accuracy (0.1 %)" if not r.get("options") else
              f"options {r['options']}") + f"; best of up to {r['repeats']} runs.", ""]
    rows = []
    for c in r["cases"]:
        if "error" in c:
            rows.append([c["name"], c["kind"], "(failed)", "-", "-", "-", "-", "-"])
            continue
        rows.append([f"L {c['length']:g}, D {c['gap']:g}, {c['angle']:g} deg, u0 {c['u0']:g}",
                     c["kind"], _best(c), seconds(c["median_seconds"]), f"{c['unknowns']:,}",
                     num(c["error_estimate_relative"], 2),
                     "yes" if c["accuracy_met"] else "**no**", num(c["other_cores"], 2)])
    out += table(("case", "kind", "best", "median", "finest grid unknowns",
                  "estimated relative error", "accuracy met", "other CPUs busy"), rows)
    e = r["entries"]
    out += ["", f"Entry cost: {len(e['rows'])} entries of the seeded sample "
            f"(`pbgrid.bench.sample`, seed {e['seed']}, indices "
            f"{', '.join(map(str, e['indices']))}), one numba thread each; wall seconds "
            "(CPU seconds of this process in brackets):", ""]
    rows = []
    for kind, s in e["summary"].items():
        if "seconds_mean" not in s:
            rows.append([kind, s["entries"], "-", "-", "-", "-", s.get("failed", 0)])
            continue
        rows.append([kind, s["entries"]] + [
            f"{seconds(s['seconds_' + k])} ({seconds(s['cpu_seconds_' + k])})"
            for k in ("mean", "median", "worst")] + [f"{round(s['nodes_median']):,}",
                                                     s["failed"]])
    out += table(("entries", "n", "mean", "median", "worst", "median nodes", "failed"), rows)
    return out


def _tables(r) -> list[str]:
    out = [f"`pbgrid table build` of one {r['entries']}-entry spec, a fresh file each time; "
           "wall time includes starting the workers.", ""]
    rows = []
    for m in r["modes"]:
        if "wall_seconds" not in m:
            rows.append([m["label"], m.get("skipped") or "(failed)", "-", "-", "-"])
            continue
        rows.append([m["label"], seconds(m["wall_seconds"]), num(m["entries_per_second"], 3),
                     num(m.get("speedup_vs_local_1"), 3), num(m["other_cores"], 2)])
    out += table(("mode", "wall", "entries / s", "vs 1 worker", "other CPUs busy"), rows)
    if "identical_values" in r:
        out += ["", "Values identical across modes: "
                + ("yes." if r["identical_values"] else "**no**.")]
    return out


def _lookups(r) -> list[str]:
    shape = " x ".join(f"{v} {k}" for k, v in r["table"]["shape"].items())
    out = [f"{r['queries']:,} random queries in a table of {shape} nodes "
           f"({r['table']['source']}); best of {r['repeats']} runs.", ""]
    out += table(("method", "queries / s", "per CPU second", "other CPUs busy"),
                 [[m["label"], num(m["queries_per_second"], 3),
                   num(m.get("queries_per_cpu_second"), 3), num(m["other_cores"], 2)]
                  for m in r["methods"]])
    out += ["", "Ratios (same run): " + "; ".join(f"{k} {num(v, 3)}"
                                                   for k, v in r["ratios"].items()) + "."]
    e = r["interpolation_error"]
    if "error" in e:
        return out + ["", f"Interpolation error: failed ({e['error']})."]
    f, x = e["F_total_relative_error"], e["x_center_error"]
    coarse = ("; two or three nodes per axis, far coarser than a real table, so this checks "
              "the validation path, not a table's accuracy (docs/lookup.md)"
              if e["source"] == "built in this run" else "")
    out += ["", f"Interpolation error of a table ({e['source']}{coarse}; {e['entries']} entries, "
            f"{e['samples']} off-node samples solved again): |F_total| relative error median "
            f"{num(f['median'], 2)}, 90th percentile {num(f['p90'], 2)}, largest "
            f"{num(f['max'], 2)}; x_center error / length median {num(x['median'], 2)}, "
            f"largest {num(x['max'], 2)}."]
    return out


_SECTIONS = (("solver", "Solvers on a refinement series", _solver),
             ("force", "compute_force and the cost of table entries", _force),
             ("tables", "Table builds", _tables),
             ("lookups", "Lookups", _lookups))


def sections(records: dict, level: int = 2) -> list[str]:
    """Markdown lines: one section per suite that ran (failed ones say so)."""
    out = []
    for name, title, fn in _SECTIONS:
        rec = records.get(name)
        if rec is None:
            continue
        out += ["#" * level + f" {title} (`{name}`)", ""]
        if rec["status"] != "ok":
            out += [f"Failed: {rec.get('error')}", ""]
            continue
        out += fn(rec["results"]) + ["", load_line(rec), ""]
    return out


def summary(records: dict, notes=()) -> str:
    first = next(iter(records.values()), None)
    out = ["# pbgrid benchmarks", ""]
    if first is not None:
        out += [f"Level: {first['level']}. Machine: {machine(first['environment'])}.", "",
                "Times marked * were disturbed: other processes kept more than 0.2 CPUs "
                "busy meanwhile. Ratios compare methods measured in this run.", ""]
    out += sections(records)
    out += [f"- {n}" for n in notes]
    return "\n".join(out).rstrip()


def plots(records: dict, out) -> list[str]:
    """Write the PNG plots there is data for; returns notes (e.g. matplotlib missing)."""
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return ["plots skipped: matplotlib is not installed (pip install matplotlib)"]
    written = []
    solver = records.get("solver", {})
    if solver.get("status") == "ok":
        fig, ax = plt.subplots(figsize=(6, 4.5))
        r = solver["results"]
        for m in r["methods"]:
            pts = [(s["unknowns"], s["methods"][m]["best_seconds"]) for s in r["sizes"]
                   if "best_seconds" in s["methods"].get(m, {})]
            if pts:
                ax.loglog(*zip(*pts), "o-", label=LABELS[m])
        ax.set_xlabel("unknowns")
        ax.set_ylabel("seconds (best)")
        ax.set_title("one solve, " + solver["environment"].get("cpu_model", "")[:40],
                     fontsize=9)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
        written.append(_save(fig, out / "solver_time.png"))
    lookups = records.get("lookups", {})
    if lookups.get("status") == "ok":
        rows = lookups["results"]["methods"]
        fig, ax = plt.subplots(figsize=(6, 4))
        ax.barh([m["label"] for m in rows], [m["queries_per_second"] for m in rows])
        ax.set_xscale("log")
        ax.set_xlabel("queries per second")
        ax.invert_yaxis()
        written.append(_save(fig, out / "lookup_throughput.png"))
    force = records.get("force", {})
    if force.get("status") == "ok":
        rows = [e for e in force["results"]["entries"]["rows"] if "seconds" in e
                and "error" not in e]
        if rows:
            fig, ax = plt.subplots(figsize=(6, 4))
            for k, kind in enumerate(("potential", "charge")):
                sec = sorted(e["cpu_seconds"] for e in rows if e["kind"] == kind)
                if sec:
                    ax.plot(sec, [k] * len(sec), "o", alpha=0.6, label=f"constant {kind}")
            ax.set_xscale("log")
            ax.set_yticks([0, 1], ["potential", "charge"])
            ax.set_ylim(-0.5, 1.5)
            ax.set_xlabel("CPU seconds per entry (compute_force, one thread)")
            written.append(_save(fig, out / "entry_cost.png"))
    plt.close("all")
    return []


def _save(fig, path):
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    return path
