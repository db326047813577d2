"""The data-driven figures on real results: the optimiser's Pareto front and alignability
map, the simulator's success-rate sweeps, and ``gripalign plot pareto|map|success|animate``.

Each figure is read back from its artists and compared with the result object's arrays
and with facts that do not come from the plotting code (non-domination checked pairwise,
θ_C of the part, the certificate's window, success counts out of the trials)."""

from __future__ import annotations

import math

import matplotlib
import matplotlib.pyplot as plt
import numpy as np
import pytest

from gripalign_opt import (alignability_map, certify, example_design, load_problem,
                           pareto_front, plots)
from gripalign_opt.cli import main
from gripalign_opt.sim.sweep import sweep

matplotlib.use("Agg")


@pytest.fixture(scope="module")
def fig11():
    return load_problem("fig11")


@pytest.fixture(scope="module")
def front(fig11, fig11_optimum):
    return pareto_front(fig11, fig11_optimum, n=3)


def test_pareto_front_figure(front, tmp_path):
    ax = plots.plot_pareto_front(front)
    g = plots.lines_by_gid(ax)
    x, y = g["front"].get_data()
    o = np.argsort(front.closure_margin)
    np.testing.assert_array_equal(x, front.closure_margin[o])
    np.testing.assert_array_equal(y, front.half_width_mm[o])
    # pairwise: no plotted point is dominated by another (both figures maximised)
    for i in range(len(x)):
        for j in range(len(x)):
            assert not (x[j] >= x[i] and y[j] >= y[i] and (x[j] > x[i] or y[j] > y[i]))
    # the front's widest design is the optimiser's, and its certificate agrees
    k = int(np.argmax(front.half_width_mm))
    c = certify(front.designs[k].problem, front.designs[k])
    assert c.valid and math.isclose(c.half_width_mm, front.half_width_mm[k], abs_tol=1e-9)
    assert "optimiser's design" in [t.get_text() for t in ax.texts]
    ax.figure.savefig(tmp_path / "p.png")
    plt.close(ax.figure)


def test_alignability_map_figure(fig11, tmp_path):
    below, above = 0.5 * math.degrees(fig11.theta_C), 1.2 * math.degrees(fig11.theta_C)
    amap = alignability_map(fig11, [below, above], progress=False)
    ax = plots.plot_map(amap)
    g = plots.lines_by_gid(ax)
    t, h = g["half_width"].get_data()
    np.testing.assert_array_equal(t, [below, above])
    assert h[0] == amap.half_width_mm[0] > 0
    # past theta_C the part cannot topple (the paper's Sec. V): no design, marked on the axis
    assert math.isnan(h[1]) and amap.half_width_mm[1] == 0
    lim = [k for k in g if k.startswith("limiting:")]
    assert len(lim) == 1 and g[lim[0]].get_data()[0].tolist() == [above]
    assert g["mark:θ_C"].get_xdata()[0] == pytest.approx(math.degrees(fig11.theta_C))
    ax.figure.savefig(tmp_path / "m.png")
    plt.close(ax.figure)


def test_success_figure_of_sweeps(fig11, tmp_path):
    d = example_design("fig12")
    offs = [0.0, 6.0]  # 6 mm is far outside the paper design's window
    s = sweep(fig11, d, offsets=offs, trials=2, processes=1, progress=False, seed=1)
    w = certify(fig11, d).offset_window_mm
    ax = plots.plot_sweeps({"paper": s}, model_windows={"paper": w})
    g = plots.lines_by_gid(ax)
    x, y = g["rate:paper"].get_data()
    np.testing.assert_array_equal(x, offs)
    np.testing.assert_allclose(y, 100 * s.counts["success"] / 2)
    assert set(np.asarray(y).tolist()) <= {0.0, 50.0, 100.0}  # counts out of 2 trials
    assert list(g["window:paper"].get_xdata()) == pytest.approx(list(w))
    assert "2 trials per offset" in ax.get_title()
    ax.figure.savefig(tmp_path / "s.png")
    plt.close(ax.figure)


def test_cli_plot_result_kinds(tmp_path, capsys, reuse_optimize):
    out = tmp_path / "s.png"
    assert main(["plot", "success", "--example", "fig12", "--trials", "1", "--offsets",
                 "-0.5", "0.5", "0.5", "--processes", "1", "-o", str(out)]) == 0
    assert out.read_bytes()[:4] == b"\x89PNG"
    assert "model window [-" in capsys.readouterr().out
    # no design given: the part's optimised and sampled designs, and for fig11 the paper's
    assert main(["plot", "success", "--k", "3", "--trials", "1", "--offsets", "0", "0", "1",
                 "--processes", "1", "-o", str(out)]) == 0
    printed = capsys.readouterr().out
    for name in ("optimised:", "sampled (k = 3):", "paper (Fig. 12):"):
        assert name in printed
    dj = tmp_path / "d.json"
    assert main(["check", "--example", "fig12", "--no-window", "-o", str(dj)]) == 0
    capsys.readouterr()
    assert main(["plot", "success", str(dj), str(dj), "--trials", "1", "--offsets", "0", "0",
                 "1", "--processes", "1", "-o", str(out)]) == 0
    assert "2: paper" in capsys.readouterr().out


@pytest.mark.heavy
def test_cli_plot_pareto_and_map(tmp_path, reuse_optimize):
    out = tmp_path / "p.svg"
    assert main(["plot", "pareto", "fig11", "--n", "2", "-o", str(out)]) == 0
    assert out.read_bytes().startswith(b"<?xml")
    out_map = tmp_path / "m.pdf"
    assert main(["plot", "map", "fig11", "--n", "1", "-o", str(out_map)]) == 0
    assert out_map.read_bytes()[:4] == b"%PDF"


def test_cli_plot_animate_and_errors(tmp_path, capsys):
    out = tmp_path / "s.png"
    gif = tmp_path / "a.gif"
    assert main(["plot", "animate", "--example", "fig12", "-o", str(gif)]) == 0
    from PIL import Image

    with Image.open(gif) as im:
        assert im.format == "GIF" and im.n_frames > 10
    for args, what in ((["plot", "animate", "--example", "fig12", "-o", str(tmp_path / "a.png")],
                        ".gif"),
                       (["plot", "animate", "fig11", "-o", str(gif)], "needs a design"),
                       (["plot", "map", "fig11", "lever", "-o", str(out)], "one part"),
                       (["plot", "success", "--trials", "0", "-o", str(out)], "--trials")):
        assert main(args) == 2
        err = capsys.readouterr().err
        assert what in err and err.count("\n") == 1
