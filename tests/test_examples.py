"""The paper-comparison example and the plotting functions, on a coarse grid."""

import csv

import numpy as np
import pytest

import pbgrid

from measure import load_script

ARGS = ["--spacing", "0.125", "--lengths", "2", "4", "--potentials", "2", "4",
        "--angles", "0", "45", "90", "--quiet"]


def load_example():
    return load_script("examples/paper_comparison.py")


@pytest.fixture(scope="module")
def example():
    return load_example()


@pytest.fixture(scope="module")
def table(example, tmp_path_factory):
    path = tmp_path_factory.mktemp("example") / "forces.csv"
    assert example.main([*ARGS, "--csv", str(path)]) == 0
    with open(path, newline="") as fh:
        reader = csv.DictReader(fh)
        header = reader.fieldnames
        rows = [{k: float(v) for k, v in r.items()} for r in reader]
    return header, rows


def cases(rows):
    """{(u0, length): rows sorted by angle}."""
    out = {}
    for r in rows:
        out.setdefault((r["u0"], r["length"]), []).append(r)
    return {k: sorted(v, key=lambda r: r["angle"]) for k, v in out.items()}


def test_csv_columns_and_cases(example, table):
    header, rows = table
    assert tuple(header) == example.COLUMNS
    assert len(rows) == 2 * 2 * 3
    assert {(r["u0"], r["length"], r["angle"]) for r in rows} == {
        (u0, L, a) for u0 in (2.0, 4.0) for L in (2.0, 4.0) for a in (0.0, 45.0, 90.0)}
    assert all(r["gap"] == 1.0 and r["spacing"] == pytest.approx(0.125, rel=0.05)
               for r in rows)


def test_forces_are_consistent(table):
    _, rows = table
    for r in rows:
        assert r["F_total"] > r["F_osmotic"] > 0
        assert r["F_maxwell"] == pytest.approx(r["F_total"] - r["F_osmotic"], rel=1e-12)
        assert 0 < r["maxwell_share"] < 1
        assert r["maxwell_share"] == pytest.approx(1 - r["F_osmotic"] / r["F_total"],
                                                   rel=1e-12)
        assert np.isnan(r["error_estimate"])   # one grid: no error estimate


def test_trends_with_angle_and_length(table):
    """What the solver shows (and the paper argues): opening the plates lowers the force
    but raises the Maxwell share, the parallel pair having the smallest share; for
    parallel plates the Maxwell part is an end effect, about the same for each length,
    so its share falls as the plates get longer; a higher potential pushes harder."""
    _, rows = table
    by_case = cases(rows)
    for (u0, L), series in by_case.items():
        totals = [r["F_total"] for r in series]
        shares = [r["maxwell_share"] for r in series]
        assert totals == sorted(totals, reverse=True), (u0, L, totals)
        assert shares == sorted(shares), (u0, L, shares)
    for u0 in (2.0, 4.0):
        short, long_ = by_case[(u0, 2.0)][0], by_case[(u0, 4.0)][0]
        assert long_["F_maxwell"] == pytest.approx(short["F_maxwell"], rel=0.05)
        assert long_["maxwell_share"] < short["maxwell_share"]
    for L in (2.0, 4.0):
        for a in range(3):
            assert by_case[(4.0, L)][a]["F_total"] > by_case[(2.0, L)][a]["F_total"]


def test_bad_input_is_one_line_and_nonzero(example, capsys):
    assert example.main(["--spacing", "0.125", "--lengths", "-1", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "length" in err and err.count("\n") == 1


@pytest.mark.slow
def test_plot_force_writes_png(tmp_path):
    pytest.importorskip("matplotlib")
    from pbgrid.plot import plot_force

    sol = pbgrid.solve(pbgrid.PlatePair(2.0, 1.0, angle=45.0), pbgrid.ConstantPotential(4.0),
                       spacing=0.125)
    path = tmp_path / "force.png"
    plot_force(sol, path)
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and path.stat().st_size > 10_000


@pytest.mark.slow
def test_example_plots(example, tmp_path):
    pytest.importorskip("matplotlib")
    from pbgrid.plot import plot_comparison

    comparison, force = tmp_path / "comparison.png", tmp_path / "force.png"
    assert example.main([*ARGS, "--plot", str(comparison), "--force-plot", str(force)]) == 0
    for path in (comparison, force):
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and path.stat().st_size > 10_000
    with pytest.raises(ValueError, match="empty"):
        plot_comparison([], tmp_path / "none.png")


@pytest.mark.slow
def test_plot_force_legend_reports_the_given_force(tmp_path):
    """With a force given (compute_force's, extrapolated) the legend shows its values and
    the panel says the curves come from the one grid drawn; without, the grid's own."""
    pytest.importorskip("matplotlib")
    from pbgrid.plot import plot_force

    sol = pbgrid.solve(pbgrid.PlatePair(2.0, 1.0), pbgrid.ConstantPotential(2.0), spacing=0.125)
    own = pbgrid.midplane_force(sol)
    reported = pbgrid.Force(total=9.87654, osmotic=8.5, maxwell=1.37654, x_center=1.0,
                            moment=0.0)

    def legend(fig):
        ax = fig.axes[1]
        return [t.get_text() for t in ax.get_legend().get_texts()], ax.get_title()

    texts, title = legend(plot_force(sol, tmp_path / "own.png"))
    assert texts[0] == f"total: $F$ = {own.total:.4g}" and "reported" not in title
    texts, title = legend(plot_force(sol, tmp_path / "given.png", force=reported))
    assert texts[0] == "total: $F$ = 9.877" and texts[1].endswith(": 8.5")
    assert "one solve at spacing 0.125" in title and "reported force" in title
