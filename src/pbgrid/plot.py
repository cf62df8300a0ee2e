"""Figures: the potential and mid-plane traction of a solution, and force-vs-angle sweeps.

matplotlib is optional (the ``[plot]`` extra) and is imported only
inside the functions. Figures are drawn on a `matplotlib.figure.Figure` with an Agg
canvas, so plotting never switches the pyplot backend of an interactive program.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Mapping

import numpy as np

__all__ = ["plot_force", "plot_comparison"]

# How far beyond the plates the potential panel reaches, in Debye lengths: the double
# layer has decayed to ~exp(-3) = 5 % there.
ZOOM_DEBYE = 3.0


def _figure(**kwargs):
    """A new Figure on an Agg canvas (no pyplot, no global backend change)."""
    try:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
    except ImportError as exc:
        raise ImportError("pbgrid's plots need matplotlib: pip install matplotlib") from exc
    fig = Figure(**kwargs)
    FigureCanvasAgg(fig)
    return fig


def _mirrored(solution):
    """x, y and u on the full domain: the half domain y >= 0 reflected to y <= 0."""
    u = np.asarray(solution.potential.transpose("x", "y").values)
    x = np.asarray(solution.potential["x"].values)
    y = np.asarray(solution.potential["y"].values)
    first = 1 if y[0] == 0.0 else 0   # do not duplicate a row on the mid-plane
    y_full = np.concatenate([-y[first:][::-1], y])
    u_full = np.concatenate([u[:, first:][:, ::-1], u], axis=1)
    return x, y_full, u_full


def _fit(lim, low, high):
    """Shift the interval ``lim`` into [low, high], then clip it if still too long."""
    a, b = lim
    if a < low:
        a, b = low, b + (low - a)
    if b > high:
        a, b = a - (b - high), high
    return [max(a, low), b]


def plot_force(solution, path: str | os.PathLike, title: str | None = None, force=None):
    """Write a PNG of the potential around the plates and of the mid-plane traction.

    Top panel: u(x, y) on both sides of the mid-plane (the solved half domain mirrored),
    filled contours with a colour bar, the plates drawn as lines, zoomed to the plates
    plus three Debye lengths. Bottom panel: the traction on the mid-plane, total
    p = 2 (cosh u - 1) + (du/dx)^2 and its osmotic and Maxwell parts, with their
    integrals in the legend and the line of action x_center.

    Parameters
    ----------
    solution : pbgrid.Solution
    path : str or path-like
        Output file (PNG).
    title : str, optional
        Figure title; default describes the pair and the surface potential.
    force : pbgrid.Force, optional
        The force the legend reports, e.g. `pbgrid.compute_force`'s extrapolated one;
        the curves are still the traction on ``solution``'s grid, and the panel says so.
        Default `pbgrid.midplane_force(solution)`.

    Returns
    -------
    matplotlib.figure.Figure

    Examples
    --------
    >>> import pbgrid, pbgrid.plot, tempfile, os
    >>> sol = pbgrid.solve(pbgrid.PlatePair(2.0, 1.0, angle=30.0),
    ...                    pbgrid.ConstantPotential(4.0), spacing=0.125)
    >>> with tempfile.TemporaryDirectory() as d:
    ...     figure = pbgrid.plot.plot_force(sol, os.path.join(d, "force.png"))
    >>> figure.axes[1].get_ylabel().startswith("$p")     # the traction panel
    True
    """
    from .force import midplane_force, midplane_traction

    pair = solution.pair
    xmin, xmax, _, ymax = pair.bounds
    xlim = [xmin - ZOOM_DEBYE, xmax + ZOOM_DEBYE]
    ylim = [-(ymax + ZOOM_DEBYE), ymax + ZOOM_DEBYE]
    # Size the potential panel to the zoom box at equal aspect, within reason; the box
    # is widened to fill the panel once the layout is known (see the end).
    width = 7.5
    top = float(np.clip((width - 1.3) * (ylim[1] - ylim[0]) / (xlim[1] - xlim[0]), 2.8, 6.0))

    fig = _figure(figsize=(width, top + 5.2), layout="constrained")
    ax_u, ax_p = fig.subplots(2, 1, height_ratios=(top + 1.4, 3.4))

    # --- potential -------------------------------------------------------------------
    x, y, u = _mirrored(solution)
    extent = (float(x[0]), float(x[-1]), float(y[0]), float(y[-1]))
    pad = 0.5 * max(xlim[1] - xlim[0], ylim[1] - ylim[0])  # room to widen the box
    ix = (x >= xlim[0] - pad) & (x <= xlim[1] + pad)
    iy = (y >= ylim[0] - pad) & (y <= ylim[1] + pad)
    x, y, u = x[ix], y[iy], u[np.ix_(ix, iy)]
    lo, hi = float(min(u.min(), 0.0)), float(max(u.max(), 0.0))
    if hi - lo == 0.0:
        hi = lo + 1.0
    filled = ax_u.contourf(x, y, u.T, levels=np.linspace(lo, hi, 21), cmap="viridis")
    # On top, so that the potential panel keeps the traction panel's width.
    fig.colorbar(filled, ax=ax_u, location="top", shrink=0.6, aspect=40,
                 label=r"$u = ze\psi/kT$")
    corners = pair.corners
    for sign in (1.0, -1.0):
        c = np.vstack([corners, corners[:1]]) if len(corners) > 2 else corners
        ax_u.plot(c[:, 0], sign * c[:, 1], color="white", lw=2.5)
        ax_u.plot(c[:, 0], sign * c[:, 1], color="crimson", lw=1.2)
    ax_u.axhline(0.0, color="white", lw=0.6, ls=":")
    ax_u.set_xlabel(r"$x\,/\,\lambda_D$")
    ax_u.set_ylabel(r"$y\,/\,\lambda_D$")
    u0 = getattr(solution.surface, "value", float("nan"))
    fig.suptitle(title if title is not None else
                 f"L = {pair.length:g}, D = {pair.gap:g}, angle = {pair.angle:g} deg, "
                 f"u0 = {u0:g}   (spacing {solution.spacing:.4g})")

    # --- mid-plane traction ----------------------------------------------------------
    xp, osmotic, maxwell = midplane_traction(solution)
    reported = force is not None
    force = midplane_force(solution) if force is None else force
    ax_p.plot(xp, osmotic + maxwell, color="black", lw=2.0,
              label=f"total: $F$ = {force.total:.4g}")
    ax_p.plot(xp, osmotic, color="tab:blue", lw=1.4,
              label=f"osmotic $2(\\cosh u - 1)$: {force.osmotic:.4g}")
    ax_p.plot(xp, maxwell, color="tab:orange", lw=1.4,
              label=f"Maxwell $(\\partial u/\\partial x)^2$: {force.maxwell:.4g} "
                    f"({100.0 * force.maxwell_fraction:.1f} %)")
    ax_p.axvline(force.x_center, color="gray", ls="--", lw=1.0,
                 label=f"line of action $x_c$ = {force.x_center:.3g}")
    # Headroom above the curves for the legend (a long parallel pair fills the width).
    ax_p.set_ylim(0.0, 1.45 * float(np.max(osmotic + maxwell)))
    ax_p.set_xlabel(r"$x\,/\,\lambda_D$")
    ax_p.set_ylabel(r"$p\,/\,n_0 kT$")
    ax_p.set_title("traction on the mid-plane y = 0 (force per depth in $n_0 kT \\lambda_D$)"
                   + (f"\ncurves: one solve at spacing {solution.spacing:.4g}; legend: the "
                      "reported force" if reported else ""), fontsize="medium")
    ax_p.legend(loc="upper right", fontsize="small")
    ax_p.grid(alpha=0.3)
    # Equal aspect by widening the zoom box to the panel's final shape (not with
    # set_aspect, which would shrink the panel and misalign it with the traction panel).
    fig.canvas.draw()
    box = ax_u.get_window_extent()
    shape = box.height / box.width
    rx, ry = xlim[1] - xlim[0], ylim[1] - ylim[0]
    if ry / rx < shape:
        ylim = [-0.5 * shape * rx, 0.5 * shape * rx]
    else:
        grow = 0.5 * (ry / shape - rx)
        xlim = [xlim[0] - grow, xlim[1] + grow]
    xlim = _fit(xlim, extent[0], extent[1])
    ylim = _fit(ylim, extent[2], extent[3])
    ax_u.set_xlim(xlim)
    ax_u.set_ylim(ylim)
    ax_p.set_xlim(xlim)
    fig.savefig(os.fspath(path), dpi=120)
    return fig


def _column(rows, key):
    return np.array([float(r[key]) for r in rows])


def plot_comparison(rows: Iterable[Mapping], path: str | os.PathLike) -> None:
    """Write a PNG of total and osmotic force and the Maxwell share against angle.

    Parameters
    ----------
    rows : iterable of mappings
        One per case, with keys ``u0``, ``length``, ``angle``, ``F_total``, ``F_osmotic``
        and optionally ``maxwell_share`` (else 1 - F_osmotic / F_total). Values may be
        strings, as read back by `csv.DictReader`. One line is drawn per (u0, length).
    path : str or path-like
        Output file (PNG).
    """
    rows = list(rows)
    if not rows:
        raise ValueError("rows is empty: plot_comparison needs at least one case")
    missing = {"u0", "length", "angle", "F_total", "F_osmotic"} - set(rows[0])
    if missing:
        raise ValueError(f"rows lack the keys {sorted(missing)}; each row needs u0, length, "
                         "angle, F_total and F_osmotic")
    u0 = _column(rows, "u0")
    length = _column(rows, "length")
    angle = _column(rows, "angle")
    total = _column(rows, "F_total")
    osmotic = _column(rows, "F_osmotic")
    share = (_column(rows, "maxwell_share") if "maxwell_share" in rows[0]
             else 1.0 - osmotic / total)

    fig = _figure(figsize=(11.0, 4.8), layout="constrained")
    ax_f, ax_s = fig.subplots(1, 2)
    potentials = sorted(set(u0))
    lengths = sorted(set(length))
    cmap_names = ("Blues", "Oranges", "Greens", "Reds", "Purples", "Greys")
    markers = ("o", "s", "^", "D", "v", "P", "X")
    from matplotlib import colormaps

    for a, p in enumerate(potentials):
        cmap = colormaps[cmap_names[a % len(cmap_names)]]
        for b, L in enumerate(lengths):
            sel = (u0 == p) & (length == L)
            if not sel.any():
                continue
            order = np.argsort(angle[sel])
            th = angle[sel][order]
            shade = 0.45 + 0.5 * (b + 1) / len(lengths)
            style = dict(color=cmap(shade), marker=markers[b % len(markers)], ms=4)
            label = f"u0 = {p:g}, L = {L:g}"
            ax_f.plot(th, total[sel][order], ls="-", label=label, **style)
            ax_f.plot(th, osmotic[sel][order], ls="--", mfc="none", **style)
            ax_s.plot(th, 100.0 * share[sel][order], ls="-", label=label, **style)

    ax_f.set_yscale("log")
    ax_f.set_xlabel("angle between the plates (deg)")
    ax_f.set_ylabel(r"$F\,/\,n_0 kT \lambda_D$ (per unit depth)")
    ax_f.set_title(r"$F_{total}$ (solid) and $F_{osmotic}$ (dashed)")
    ax_s.set_xlabel("angle between the plates (deg)")
    ax_s.set_ylabel(r"Maxwell share $1 - F_{osmotic}/F_{total}$ (%)")
    ax_s.set_title("share missed by the osmotic-only formula")
    ax_s.set_ylim(bottom=0.0)
    for ax in (ax_f, ax_s):
        ax.set_xticks(sorted(set(angle)))
        ax.grid(alpha=0.3)
    ax_s.legend(fontsize="small", ncols=1 if len(potentials) * len(lengths) <= 6 else 2)
    gaps = sorted({float(r["gap"]) for r in rows}) if "gap" in rows[0] else []
    if gaps:
        fig.suptitle("gap D = " + ", ".join(f"{g:g}" for g in gaps) + r" $\lambda_D$")
    fig.savefig(os.fspath(path), dpi=120)
