"""`pbgrid table plot`: force against gap for a few lengths and angles, before trusting it.

Two panels side by side, F_total and F_osmotic against the gap on log-log axes (the
double-layer force falls off roughly exponentially with the gap), for up to three
lengths (colours) and three angles (line styles) of the table, at the middle potential or
charge and the first thickness. Filled markers are entries within their accuracy, open
ones missed it; failed and missing entries leave gaps in the lines.
"""

from __future__ import annotations

import numpy as np

from .schema import STATUS, open_table

__all__ = ["plot_table"]

STYLES = ("-", "--", ":")


def _pick(values: np.ndarray, count: int = 3) -> list[int]:
    """Indices of up to ``count`` values spread over an axis (first, middle, last)."""
    if values.size <= count:
        return list(range(values.size))
    return sorted({int(round(k)) for k in np.linspace(0, values.size - 1, count)})


def plot_table(path, out) -> None:
    """Write a figure of a table file's forces against the gap.

    Parameters
    ----------
    path : str or Path
        The table file.
    out : str or Path
        The figure (PNG, PDF or SVG, from the suffix).

    Examples
    --------
    >>> plot_table("quick.nc", "quick.png")  # doctest: +SKIP
    """
    try:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
        from matplotlib.ticker import NullFormatter
    except ImportError as exc:
        raise ImportError("table plots need matplotlib: pip install matplotlib") from exc

    ds = open_table(path)
    value = ds.attrs["surface"]
    fixed = {}
    for name in (value, "thickness"):
        if name in ds.dims:
            k = ds.sizes[name] // 2 if name == value else 0
            fixed[name] = float(ds[name].values[k])
            ds = ds.isel({name: k})
        elif name in ds.coords:
            fixed[name] = float(ds[name].values)
    lengths = ds["length"].values
    angles = ds["angle"].values
    gap = ds["gap"].values

    fig = Figure(figsize=(11, 4.5), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, 2, sharex=True, sharey=True)
    colours = ["C0", "C1", "C2"]
    drawn = False
    for axis, variable, label in ((axes[0], "F_total", "F_total (osmotic + Maxwell)"),
                                  (axes[1], "F_osmotic", "F_osmotic")):
        for colour, i in zip(colours, _pick(lengths)):
            for style, j in zip(STYLES, _pick(angles)):
                sel = ds.isel(length=i, angle=j)
                y = sel[variable].values
                status = sel["status"].values
                ok = status == STATUS["ok"]
                missed = status == STATUS["accuracy_not_met"]
                shown = np.where(ok | missed, y, np.nan)
                name = f"L = {lengths[i]:g}, {angles[j]:g} deg"
                axis.plot(gap, shown, style, color=colour, label=name)
                axis.plot(gap[ok], y[ok], "o", color=colour, ms=4)
                axis.plot(gap[missed], y[missed], "o", mfc="none", color=colour, ms=6)
                drawn = drawn or bool(np.any(np.isfinite(shown)))
        axis.set_xscale("log")
        # A few gaps: ticks at the table's nodes, as plain numbers ("0.5", "2").
        if gap.size <= 8:
            axis.set_xticks(gap, [f"{v:g}" for v in gap])
            axis.xaxis.set_minor_formatter(NullFormatter())
        axis.set_xlabel("gap D (Debye lengths)")
        axis.set_title(label)
        axis.grid(True, which="both", alpha=0.3)
    forces = np.concatenate([ds[v].values.ravel() for v in ("F_total", "F_osmotic")])
    if drawn and np.all(forces[np.isfinite(forces)] > 0):
        axes[0].set_yscale("log")
    axes[0].set_ylabel("force per unit depth (n0 kT lambda_D)")
    fig.legend(*axes[0].get_legend_handles_labels(), loc="outside right center", fontsize=8)
    where = ", ".join(f"{k} = {v:g}" for k, v in fixed.items())
    fig.suptitle(f"{ds.attrs['title']}: {where}; open markers missed the accuracy "
                 f"{float(ds.attrs['accuracy']):g}", fontsize=10)
    fig.savefig(out)
