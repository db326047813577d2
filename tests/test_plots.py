"""Tests of gripalign_opt.plots and ``gripalign plot``: every figure renders, and the data
it draws match an independent evaluation (brute-force geometry from the paper's Fig. 11
numbers, force balances solved one configuration at a time, hand-made fronts)."""

from __future__ import annotations

import math

import matplotlib
import matplotlib.pyplot as plt
import numpy as np
import pytest

from gripalign_opt import GripAlignError, load_problem, plots
from gripalign_opt.cli import main
from gripalign_opt.toppling import rolling_multipliers

matplotlib.use("Agg")

# The paper's Fig. 11 part (Sec. VIII), canonical frame, and its COM.
FIG11_V = np.array([[0.0, 0.0], [51.2, 0.0], [64.1, 57.2], [37.5, 96.2], [-32.2, 44.6]])
FIG11_COM = np.array([21.9, 42.3])


def rot(pts, th):
    c, s = math.cos(th), math.sin(th)
    return np.asarray(pts, dtype=float) @ np.array([[c, s], [-s, c]])


def chord_ends(poly, h):
    """Brute force: x of the left and right ends of the line z = h across a convex polygon,
    and the 0-based edge of the right end (the edge going up)."""
    xs, right_edge = [], None
    n = len(poly)
    for i in range(n):
        a, b = poly[i], poly[(i + 1) % n]
        if (a[1] - h) * (b[1] - h) < 0 or (b[1] == h and a[1] < h):
            x = a[0] + (h - a[1]) / (b[1] - a[1]) * (b[0] - a[0])
            xs.append(x)
            if b[1] > a[1]:
                right_edge = i
    return (min(xs), max(xs), right_edge) if xs else (np.nan, np.nan, None)


@pytest.fixture(autouse=True)
def _close():
    yield
    plt.close("all")


def _png_ok(ax_or_fig, tmp_path, name):
    fig = getattr(ax_or_fig, "figure", ax_or_fig)
    out = tmp_path / f"{name}.png"
    plots.save_figure(fig, str(out), dpi=60)
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


# ---------------------------------------------------------------- Fig. 6
def test_functions_match_brute_force_geometry(fig11, tmp_path):
    ax = plots.plot_functions(fig11, d_A_prime=5.0, n_theta=181)
    g = plots.lines_by_gid(ax)
    deg = g["R"].get_xdata()
    th = np.radians(deg)
    assert deg[0] == 0 and abs(deg[-1] - (180 - math.degrees(math.atan2(44.6, -32.2)))) < 1e-3
    R = np.array([rot(FIG11_COM[None], t)[0, 1] for t in th])
    np.testing.assert_allclose(g["R"].get_ydata(), R, atol=1e-9)
    for i in range(5):
        Vi = np.array([rot(FIG11_V[i:i + 1], t)[0, 1] for t in th])
        np.testing.assert_allclose(g[f"V{i + 1}"].get_ydata(), Vi, atol=1e-9)
    tc = 90 - math.degrees(math.atan2(42.3, 21.9))
    assert abs(g["mark:θ_C"].get_xdata()[0] - tc) < 1e-9
    assert abs(g["mark:θ_d"].get_xdata()[0] - 25.0) < 1e-9
    assert ax.get_xlabel().endswith("(deg)") and ax.get_ylabel().endswith("(mm)")
    _png_ok(ax, tmp_path, "functions")


def test_rolling_function_lines_are_the_force_balance_threshold(fig11):
    """Just above H_i* every friction value in the grid rolls the part (all three force
    magnitudes positive, the paper's left cone edge); just below, some value does not."""
    dAp = 5.0
    ax = plots.plot_functions(fig11, d_A_prime=dAp, n_theta=91)
    g = plots.lines_by_gid(ax)
    th = np.radians(g["R"].get_xdata())
    fr = fig11.friction.grid()
    checked = 0
    for gid in [k for k in g if k.startswith("H")]:
        i = int(gid[1:-1]) - 1
        H = g[gid].get_ydata()
        for j in range(0, th.size, 3):
            h = H[j]
            if not np.isfinite(h):
                continue
            poly = rot(FIG11_V, th[j])
            lo, hi = poly[i, 1], poly[(i + 1) % 5, 1]
            if not lo + 0.5 < h < hi - 0.5:
                continue  # the threshold must lie on e_i itself to be tested there
            above = [rolling_multipliers(fig11, th[j], dAp, h + 0.05, ms, mt, 1.0) for ms, mt in fr]
            below = [rolling_multipliers(fig11, th[j], dAp, h - 0.05, ms, mt, 1.0) for ms, mt in fr]
            assert all(np.all(m > 0) for m in above)
            assert any(np.any(m <= 0) for m in below)
            checked += 1
    assert checked >= 10


# ---------------------------------------------------------------- Fig. 9
def test_toppling_band_matches_force_balance(fig11, fig12, tmp_path):
    h0 = fig12.heights
    ax = plots.plot_toppling(fig11, fig12, n_theta=121)
    g = plots.lines_by_gid(ax)
    deg = g["V1"].get_xdata()
    th = np.radians(deg)
    lower = {k[6:]: g[k].get_ydata() for k in g if k.startswith("lower:")}
    upper = {k[6:]: g[k].get_ydata() for k in g if k.startswith("upper:")}
    assert set(lower) == set(upper) and len(lower) >= 2
    fr = fig11.friction.grid()
    rng = np.random.default_rng(6)
    n_in = n_out = 0
    for j in rng.choice(th.size, 25, replace=False):
        poly = rot(FIG11_V, th[j])
        for h in rng.uniform(0.5, poly[:, 1].max() + 3, 8):
            # the plotted verdict at (theta, h)
            in_band = any(lower[e][j] < h < upper[e][j] for e in lower
                          if np.isfinite(lower[e][j]))
            near = any(min(abs(h - lower[e][j]), abs(h - upper[e][j])) < 0.05
                       for e in lower if np.isfinite(lower[e][j]))
            if near:
                continue
            _, _, edge = chord_ends(poly, h)
            if edge is None or h >= poly[:, 1].max():
                truth = False  # A misses the part or passes over it: (16)
            else:
                truth = all(np.all(rolling_multipliers(fig11, th[j], h0["d_A_prime"], h, ms, mt,
                                                       side) > 0)
                            for ms, mt in fr for side in (1.0, -1.0))
            assert in_band == truth, (deg[j], h)
            n_in += truth
            n_out += not truth
    assert n_in > 15 and n_out > 15
    dA = g["d_A"]
    np.testing.assert_allclose(dA.get_ydata(), h0["d_A"])
    assert abs(dA.get_xdata()[-1] - 25.0) < 0.3
    assert "d_A:fail" not in g  # the certified Fig. 12 design satisfies (15)-(16)
    _png_ok(ax, tmp_path, "toppling")


def test_toppling_marks_the_failing_part_of_a_bad_line(fig11):
    ax = plots.plot_toppling(fig11, {"d_A": 99.0, "d_A_prime": 3.7}, n_theta=61)
    g = plots.lines_by_gid(ax)
    fail = g["d_A:fail"]
    th = np.radians(fail.get_xdata())
    failing = np.isfinite(fail.get_ydata())
    # at 99 mm A passes over v4 (96.2 mm) at theta = 0: brute force top of the part
    top = np.array([rot(FIG11_V, t)[:, 1].max() for t in th])
    assert failing[0] and np.all(failing[top < 99.0])
    with pytest.raises(GripAlignError, match="d_A"):
        plots.plot_toppling(fig11, {"d_A_prime": 3.0})


# ---------------------------------------------------------------- Fig. 12
def test_design_figure_geometry(fig11, fig12, tmp_path):
    h, o = fig12.heights, fig12.offsets
    for theta_deg in (0.0, None):
        ax = plots.plot_design(fig11, fig12, theta_deg=theta_deg)
        g = plots.lines_by_gid(ax)
        th = math.radians(25.0 if theta_deg is None else theta_deg)
        poly = rot(FIG11_V, th)
        np.testing.assert_allclose(g["part"].get_xy()[:5], poly, atol=1e-9)
        xl, _, _ = chord_ends(poly, h["d_A_prime"])
        _, xr, _ = chord_ends(poly, h["d_A"])
        tips = {r: np.array([g[f"tip:{r}"].get_xdata()[0], g[f"tip:{r}"].get_ydata()[0]])
                for r in ("A", "A_prime", "B", "B_prime")}
        np.testing.assert_allclose(tips["A"], [xr, h["d_A"]], atol=1e-9)
        np.testing.assert_allclose(tips["A_prime"], [xl, h["d_A_prime"]], atol=1e-9)
        np.testing.assert_allclose(tips["B"], [xr + o["x_AB"], h["d_B"]], atol=1e-9)
        np.testing.assert_allclose(tips["B_prime"], [xl + o["x_A_prime_B_prime"], h["d_B_prime"]],
                                   atol=1e-9)
        com = rot(FIG11_COM[None], th)[0]
        np.testing.assert_allclose([g["com"].get_xdata()[0], g["com"].get_ydata()[0]], com)
        # cones: the driving tips always, the fixturing ones only in the final pose
        cones = {k[5:] for k in g if k.startswith("cone:")}
        expect = {"A", "A_prime", "P"} | ({"B", "B_prime"} if theta_deg is None else set())
        assert cones == expect
        tri = g["cone:A"].get_xy()[:3]
        u, v = tri[1] - tri[0], tri[2] - tri[0]
        ang = math.degrees(math.acos(u @ v / np.linalg.norm(u) / np.linalg.norm(v)))
        assert abs(ang - 10.0) < 1e-6  # 2 alpha_t max = 2 x 5 degrees
        # the plates sit clear of the part
        r, l = g["jaw:right"], g["jaw:left"]
        assert r.get_x() > poly[:, 0].max() and l.get_x() + l.get_width() < poly[:, 0].min()
        assert ax.get_xlabel().startswith("x (mm)")
        _png_ok(ax, tmp_path, f"design{theta_deg}")
    fig = plots.plot_design_pair(fig11, fig12)
    assert len(fig.axes) == 2
    with pytest.raises(GripAlignError, match="theta_deg"):
        plots.plot_design(fig11, fig12, theta_deg=80.0)


# ---------------------------------------------------------------- region
def test_feasible_region_against_brute_force(fig11, tmp_path):
    reg = plots.feasible_region(fig11, n=14)
    ap, a, ok = reg["d_A_prime"], reg["d_A"], reg["feasible"]
    assert ok.any() and (~ok).any()
    th = np.radians(np.linspace(0.0, 25.0, 11))
    fr = fig11.friction.corners()
    polys = [rot(FIG11_V, t) for t in th]
    top = min(p[:, 1].max() for p in polys)          # (16) over [0, theta_d]
    vn = min(p[4, 1] for p in polys)                  # A' below v_n
    for i, j in zip(*np.nonzero(ok)):
        assert a[i] < top and ap[j] < vn
        for t in th:
            lam = [rolling_multipliers(fig11, t, ap[j], a[i], ms, mt, s)
                   for ms, mt in fr for s in (1.0, -1.0)]
            assert all(np.all(m > 0) for m in lam), (ap[j], a[i], math.degrees(t))
    # pairs that pass over the part somewhere on [0, theta_d] are all infeasible
    assert not ok[a >= top].any()
    ax = plots.plot_feasible_region(fig11, region=reg, optimum=(3.7, 95.6))
    g = plots.lines_by_gid(ax)
    np.testing.assert_array_equal(np.ma.filled(g["region"].get_array(), np.nan), reg["margin_mm"])
    assert g["optimum"].get_xdata()[0] == 3.7
    _png_ok(ax, tmp_path, "region")


def test_region_shows_the_sampler_points(fig11):
    from gripalign_opt import sample_designs

    res = sample_designs(fig11, 3, rank=False, progress=False)
    reg = plots.feasible_region(fig11, n=8)
    ax = plots.plot_feasible_region(fig11, sample=res, region=reg)
    g = plots.lines_by_gid(ax)
    # candidates: k = 3 A' heights on e5 times 3 per visible edge for A (e1, e2, e3 at 25 deg)
    assert len(g["sample:candidates"].get_xdata()) == 3 * 9
    pairs = {(d.heights["d_A_prime"], d.heights["d_A"]) for d in res.designs}
    got = set(zip(g["sample:solutions"].get_xdata(), g["sample:solutions"].get_ydata()))
    assert got == pairs
    assert "sample:half_width" not in g  # unranked: no windows to show


def test_region_colours_pairs_by_the_best_window(fig11):
    from gripalign_opt import sample_designs

    res = sample_designs(fig11, 3, rank=True, progress=False)
    best = {}
    for d in res.designs:
        key = (d.heights["d_A_prime"], d.heights["d_A"])
        best[key] = max(best.get(key, 0.0), d.certificate.half_width_mm)
    ax = plots.plot_feasible_region(fig11, sample=res, region=plots.feasible_region(fig11, n=6))
    sc = plots.lines_by_gid(ax)["sample:half_width"]
    got = {tuple(xy): v for xy, v in zip(sc.get_offsets(), sc.get_array())}
    assert got.keys() == best.keys()
    for k, v in best.items():
        assert abs(got[k] - v) < 1e-12


# ---------------------------------------------------------------- data-driven
def test_pareto_front_by_hand(tmp_path):
    c = [0.1, 0.2, 0.15, 0.05, 0.2, 0.02]
    w = [1.0, 0.8, 0.5, 1.2, 0.7, 1.1]
    ax = plots.plot_pareto(w, c, labels=list("abcdef"))
    f = plots.lines_by_gid(ax)["front"]
    assert list(zip(f.get_xdata(), f.get_ydata())) == [(0.05, 1.2), (0.1, 1.0), (0.2, 0.8)]
    assert len(plots.lines_by_gid(ax)["points"].get_xdata()) == 6
    _png_ok(ax, tmp_path, "pareto")
    with pytest.raises(GripAlignError, match="closure_margin"):
        plots.plot_pareto([1.0, 2.0], [0.1])


def test_alignability_map(tmp_path):
    t = [30.0, 10.0, 20.0, 40.0]
    hw = [0.5, 1.0, np.nan, 0.0]
    lim = ["", None, "theta_d < theta_E", "toppling (15)"]
    ax = plots.plot_alignability_map(t, hw, lim)
    g = plots.lines_by_gid(ax)
    np.testing.assert_array_equal(g["half_width"].get_xdata(), [10, 20, 30, 40])
    np.testing.assert_array_equal(g["half_width"].get_ydata(), [1.0, np.nan, 0.5, np.nan])
    assert list(g["limiting:theta_d < theta_E"].get_xdata()) == [20.0]
    assert list(g["limiting:toppling (15)"].get_xdata()) == [40.0]
    assert ax.get_xlabel().endswith("(deg)") and ax.get_ylabel().endswith("(mm)")
    _png_ok(ax, tmp_path, "amap")


def test_success_rate(tmp_path):
    x = np.array([0.5, -0.5, 0.0])
    ax = plots.plot_success_rate({"paper": (x, [0.2, 0.4, 1.0]), "optimised": (x, [1, 1, 1])},
                                 model_windows={"paper": (-0.81, 0.63)})
    g = plots.lines_by_gid(ax)
    np.testing.assert_array_equal(g["rate:paper"].get_xdata(), [-0.5, 0.0, 0.5])
    np.testing.assert_allclose(g["rate:paper"].get_ydata(), [40, 100, 20])
    np.testing.assert_allclose(g["window:paper"].get_xdata(), [-0.81, 0.63])
    assert "window:optimised" not in g
    assert ax.get_xlabel().endswith("(mm)") and ax.get_ylabel().endswith("(%)")
    _png_ok(ax, tmp_path, "success")
    with pytest.raises(GripAlignError, match="fractions"):
        plots.plot_success_rate({"x": ([0.0], [50.0])})


def test_plots_draw_on_a_given_axis(fig11):
    fig, ax = plt.subplots()
    assert plots.plot_functions(fig11, ax=ax, n_theta=31) is ax
    with pytest.raises(GripAlignError, match="png"):
        plots.save_figure(fig, "out.jpg")


# ---------------------------------------------------------------- CLI
@pytest.mark.parametrize("kind,suffix,magic", [("functions", "png", b"\x89PNG"),
                                               ("toppling", "svg", b"<?xml"),
                                               ("design", "pdf", b"%PDF"),
                                               ("region", "png", b"\x89PNG")])
def test_cli_plot(tmp_path, capsys, kind, suffix, magic):
    out = tmp_path / f"{kind}.{suffix}"
    args = ["plot", kind, "--example", "fig12", "-o", str(out)]
    if kind == "region":
        args += ["--grid", "10"]
    assert main(args) == 0
    assert out.read_bytes().startswith(magic)
    assert str(out) in capsys.readouterr().out


def test_cli_plot_errors(tmp_path, capsys):
    for args, what in ((["plot", "bogus", "-o", str(tmp_path / "x.png")], "unknown kind"),
                       (["plot", "design", "fig11", "-o", str(tmp_path / "x.png")],
                        "needs a design"),
                       (["plot", "functions", "-o", str(tmp_path / "x.gif")], ".png")):
        assert main(args) == 2
        err = capsys.readouterr().err
        assert what in err and err.count("\n") == 1
    # a part file works for the part-only kinds, a design file for all of them
    assert main(["plot", "functions", "lever", "-o", str(tmp_path / "f.png")]) == 0
    dj = tmp_path / "d.json"
    assert main(["check", "--example", "fig12", "--no-window", "-o", str(dj)]) == 0
    assert main(["plot", "design", str(dj), "-o", str(tmp_path / "d.png")]) == 0
    assert (tmp_path / "d.png").read_bytes()[:4] == b"\x89PNG"


def test_design_of_another_problem_is_refused(fig12):
    with pytest.raises(GripAlignError, match="problem differs"):
        plots.plot_design(load_problem("lever"), fig12)
