"""`pbgrid table info`: what a table holds, how complete it is, how it was computed."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from .schema import AXES, FINISHED, STATUS, open_table

__all__ = ["table_summary", "format_summary"]


def table_summary(path) -> dict:
    """A JSON-serialisable summary of a table file.

    Keys: ``path``, ``title``, ``surface``, ``complete``, ``axes`` (name -> values),
    ``fixed`` (scalar coordinates), ``entries`` (count per status name and ``total``),
    ``worst_error`` (the largest relative error estimate and its entry),
    ``solver`` (accuracy, atol, max_unknowns), ``seconds`` (sum over entries),
    ``provenance`` (pbgrid version, numerics version and fingerprint, date, history),
    ``failures`` (parameters and message of each failed entry), ``whole_slices`` (for a
    table with entries missing or failed: per axis, the nodes at which every entry has
    a force, each a whole table by `ForceTable.at`; None when every entry has one),
    ``stopped_validation`` (a validation stopped part way: its journal's name,
    ``samples`` and ``solved``; else None), and any ``interpolation_*`` /
    ``validation_*`` attributes the file carries.
    """
    ds = open_table(path)
    dims = [name for name in AXES if name in ds.dims]
    status = ds["status"].transpose(*dims).values
    entries = {name: int(np.count_nonzero(status == code)) for name, code in STATUS.items()}
    entries["total"] = int(status.size)
    worst = None
    total = ds["F_total"].transpose(*dims).values
    estimate = ds["error_estimate"].transpose(*dims).values
    with np.errstate(divide="ignore", invalid="ignore"):
        relative = np.abs(estimate) / np.abs(total)
    finite = np.isfinite(relative) & (status != STATUS["not_computed"])
    if finite.any():
        k = int(np.nanargmax(np.where(finite, relative, -np.inf)))
        position = np.unravel_index(k, status.shape)
        worst = {"relative": float(relative.reshape(-1)[k]),
                 "absolute": float(estimate.reshape(-1)[k]),
                 "F_total": float(total.reshape(-1)[k]),
                 "entry": {d: float(ds[d].values[i]) for d, i in zip(dims, position)}}
    attrs = ds.attrs
    extra = {k: _plain(v) for k, v in attrs.items()
             if k.startswith(("interpolation_", "validation_"))}
    return {
        "path": str(path),
        "title": str(attrs["title"]),
        "surface": str(attrs["surface"]),
        "complete": bool(attrs["complete"]),
        "axes": {d: ds[d].values.tolist() for d in dims},
        "fixed": {name: float(ds[name].values) for name in ds.coords
                  if name in AXES and ds[name].ndim == 0},
        "entries": entries,
        "worst_error": worst,
        "solver": {"accuracy": float(attrs["accuracy"]), "atol": float(attrs["atol"]),
                   "max_unknowns": int(attrs["max_unknowns"])},
        "seconds": float(np.nansum(ds["seconds"].values)),
        "provenance": {"pbgrid_version": str(attrs["pbgrid_version"]),
                       "numerics_version": str(attrs["numerics_version"]),
                       "numerics_fingerprint": str(attrs["numerics_fingerprint"]),
                       "date_created": str(attrs["date_created"]),
                       "history": str(attrs["history"])},
        "failures": json.loads(attrs["failures"]),
        "whole_slices": _whole_slices(ds, dims, status),
        "stopped_validation": _stopped_validation(Path(path)),
        **extra,
    }


def _stopped_validation(path: Path):
    """The journal of a validation of ``path`` that was stopped part way (its file name,
    samples and solves finished), or None."""
    journal = path.with_name(path.name + ".validation.journal")
    try:
        lines = journal.read_bytes().split(b"\n")
        header = json.loads(lines[0])
        records = []
        for line in lines[1:]:
            try:
                records.append(json.loads(line))
            except ValueError:     # a last line cut short by the stop
                continue
        return {"journal": journal.name, "samples": int(header["samples"]),
                "solved": sum(r.get("status") in FINISHED for r in records)}
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        return None


def _whole_slices(ds, dims, status):
    # A force where every interpolated variable is, as `load_table` counts entries.
    usable = np.isin(status, [STATUS["ok"], STATUS["accuracy_not_met"]])
    for name in ("F_total", "F_maxwell", "x_center"):
        usable &= np.isfinite(ds[name].transpose(*dims).values)
    if usable.all():
        return None
    out = {}
    for k, d in enumerate(dims):
        whole = usable.all(axis=tuple(j for j in range(len(dims)) if j != k))
        if whole.any():
            out[d] = ds[d].values[whole].tolist()
    return out


def _plain(value):
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    return value


def _axis_text(values: list) -> str:
    values = np.asarray(values)
    if values.size == 1:
        return f"{values[0]:g}"
    text = f"{values.size} values {values[0]:g} .. {values[-1]:g}"
    if values.size > 2 and values[0] > 0:
        ratios = values[1:] / values[:-1]
        if np.allclose(ratios, ratios[0], rtol=1e-9):
            return text + " (log-spaced)"
    steps = np.diff(values)
    if values.size > 2 and np.allclose(steps, steps[0], rtol=1e-9):
        return text + " (evenly spaced)"
    return text + ": " + ", ".join(f"{v:g}" for v in values) if values.size <= 12 else text


def format_summary(summary: dict) -> str:
    """`table_summary` as readable lines."""
    lines = [f"{summary['path']}: {summary['title']}",
             f"  surface        constant {summary['surface']}",
             f"  complete       {'yes' if summary['complete'] else 'no (written part-way)'}"]
    for name, values in summary["axes"].items():
        lines.append(f"  axis {name:<9} {_axis_text(values)}")
    for name, value in summary["fixed"].items():
        lines.append(f"  fixed {name:<8} {value:g}")
    e = summary["entries"]
    lines.append(f"  entries        {e['total']}: {e['ok']} ok, {e['accuracy_not_met']} "
                 f"accuracy not met, {e['failed']} failed, {e['not_computed']} not computed")
    if summary.get("whole_slices") is not None:
        lines.append("  whole slices   " + ("; ".join(
            f"{name} " + ", ".join(f"{v:g}" for v in values)
            for name, values in summary["whole_slices"].items()) or "none"))
    stopped = summary.get("stopped_validation")
    if stopped is not None:
        lines.append(f"  validating     stopped part way: {stopped['solved']} of "
                     f"{stopped['samples']} samples solved, in {stopped['journal']}; the same "
                     "validate (or build) command again takes them up")
    worst = summary["worst_error"]
    if worst is not None:
        where = " ".join(f"{k}={v:g}" for k, v in worst["entry"].items())
        lines.append(f"  worst error    {worst['relative']:.3g} relative "
                     f"({worst['absolute']:.3g} of F_total {worst['F_total']:.6g}) at {where}")
    s = summary["solver"]
    lines.append(f"  solver         accuracy {s['accuracy']:g}, atol {s['atol']:g}, "
                 f"max_unknowns {s['max_unknowns']}")
    lines.append(f"  compute time   {summary['seconds']:.1f} s over all entries")
    p = summary["provenance"]
    lines.append(f"  computed by    pbgrid {p['pbgrid_version']}, numerics version "
                 f"{p['numerics_version']} ({p['numerics_fingerprint']}), {p['date_created']}")
    # One entry per line, under the first.
    lines.append("  history        " + "\n                 ".join(
        str(p["history"]).splitlines() or [""]))
    for failure in summary["failures"][:10]:
        where = " ".join(f"{k}={v:g}" for k, v in failure.items() if k != "message")
        lines.append(f"  failed         {where}: {failure['message']}")
    if len(summary["failures"]) > 10:
        lines.append(f"  failed         ... and {len(summary['failures']) - 10} more")
    if "interpolation_version" in summary:
        lines.append(f"  interpolation  {_rule_text(summary)}")
    # The validation's attributes, when its summary (`validation_summary`) is not shown.
    shown = ("interpolation_",) if "validation" in summary else ("interpolation_",
                                                                 "validation_")
    for key in sorted(k for k in summary if k.startswith(shown)
                      and k not in _RULE_SHOWN):
        lines.append(f"  {key:<14} {summary[key]}")
    return "\n".join(lines)


# The rule's attributes that `_rule_text` puts in one line (the prose method and the list
# of quantities are docs/lookup.md's).
_RULE_SHOWN = ("interpolation_version", "interpolation_axes", "interpolation_transforms",
               "interpolation_orders", "interpolation_coordinate_scales",
               "interpolation_force_scale", "interpolation_decay_rate",
               "interpolation_method", "interpolation_quantities")


def _rule_text(summary: dict) -> str:
    """The interpolation rule in one line: per axis its coordinate and order."""
    axes = str(summary.get("interpolation_axes", "")).split()
    transforms = str(summary.get("interpolation_transforms", "")).split()
    orders = list(np.atleast_1d(summary.get("interpolation_orders", [])))
    scales = list(np.atleast_1d(summary.get("interpolation_coordinate_scales", [])))
    if not len(axes) == len(transforms) == len(orders) == len(scales):
        return (f"version {summary['interpolation_version']}, attributes inconsistent: "
                f"axes {axes}, transforms {transforms}, orders {orders}")
    parts = []
    for axis, kind, order, scale in zip(axes, transforms, orders, scales):
        coordinate = {"log": f"ln {axis}", "reciprocal": f"1/{axis}",
                      "asinh": f"asinh({axis}/{float(scale):g})"}.get(kind, axis)
        parts.append(f"{coordinate} {'cubic' if int(order) == 3 else 'linear'}")
    return (f"version {summary['interpolation_version']}: {', '.join(parts)}; "
            f"asinh(F_total / {float(summary.get('interpolation_force_scale', 1.0)):g}), "
            f"decay rate {float(summary.get('interpolation_decay_rate', 1.0)):g} beyond the "
            "largest gap (docs/lookup.md)")
