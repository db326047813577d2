"""Physics check (issue 5): closed forms for the engine, then the paper's design.

Each closed-form test builds a bare scene (a block, one or two jaws) and compares what the
engine does with the textbook answer, on both sides of the threshold.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from gripalign_opt import GripAlignError, certify, example_design, load_problem, offset_response
from gripalign_opt.design import Design
from gripalign_opt.sim import OUTCOMES, simulate
from gripalign_opt.sim._scene import G_MM_S2, Jaw, Scene, polygon_mass_properties
from gripalign_opt.toppling import rolling_multipliers

pytest.importorskip("pymunk")
pytest.importorskip("mujoco")

ENGINES = ["pymunk", "mujoco"]


def _block_scene(w, H, mu_s, mu_t, jaws, *, force_weights=10.0, speed=2.0, r=0.05):
    V = np.array([[0.0, 0.0], [w, 0.0], [w, H], [0.0, H]])
    m, c, J = polygon_mass_properties(V, 10.0, 2.7e-3)
    return Scene(V, c, m, J, mu_s, mu_t, r, tuple(jaws), force_weights * m * G_MM_S2, speed)


def _world(engine, scene, **kw):
    from gripalign_opt.sim.core import make_world

    return make_world(engine, scene, **kw)


def test_mass_properties_closed_form():
    # rectangle w x H about its centre: m (w^2 + H^2) / 12
    V = np.array([[0.0, 0.0], [30.0, 0.0], [30.0, 50.0], [0.0, 50.0]])
    m, c, J = polygon_mass_properties(V, 2.0, 1e-3)
    assert m == pytest.approx(30 * 50 * 2 * 1e-3)
    assert c == pytest.approx([15.0, 25.0])
    assert J == pytest.approx(m * (30 ** 2 + 50 ** 2) / 12)


@pytest.mark.parametrize("engine", ENGINES)
@pytest.mark.parametrize("mu_s,mu_t", [(0.5, 0.2), (0.3, 0.0)])
def test_pushed_block_slides_below_h_star_and_tips_above(engine, mu_s, mu_t):
    w, H = 40.0, 80.0
    h_star = w * mu_t + (w / 2) * (1 - mu_s * mu_t) / mu_s
    for h, tips in ((0.95 * h_star, False), (1.05 * h_star, True)):
        jaw = Jaw(-1, ("A_prime",), np.array([[0.0, h]]), -0.05 - 1e-3)
        sc = _block_scene(w, H, mu_s, mu_t, [jaw])
        world = _world(engine, sc)
        world.step(int(round(2.5 / world.dt)))       # a 5 mm push at 2 mm/s
        s = world.state()
        theta = math.degrees(s["angle"])
        moved = s["pos"][0] - sc.com[0]
        if tips:
            assert theta < -3.0, (h, theta)
        else:
            assert abs(theta) < 0.5 and moved > 3.0, (h, theta, moved)


@pytest.mark.parametrize("engine", ENGINES)
def test_squeezed_block_held_iff_friction_carries_the_weight(engine):
    # held iff 2 mu_t F >= m g; with F = 2.5 m g the threshold is mu_t = 0.2
    fw = 2.5
    for mu_t, held in ((0.26, True), (0.14, False)):
        jr = Jaw(1, ("A",), np.array([[0.0, 20.0]]), 40.0 + 0.05 + 0.5)
        jl = Jaw(-1, ("A_prime",), np.array([[0.0, 20.0]]), -0.05 - 0.5)
        sc = _block_scene(40.0, 40.0, 0.3, mu_t, [jr, jl], force_weights=fw)
        world = _world(engine, sc)
        world.step(int(round(0.5 / world.dt)))       # close and stall
        world.set_lift_speed(10.0)
        world.step(int(round(0.3 / world.dt)))       # lift 3 mm
        world.set_lift_speed(0.0)
        world.step(int(round(0.2 / world.dt)))
        s = world.state()
        bottom = s["pos"][1] - sc.com[1]
        if held:
            assert bottom > 2.5, (mu_t, bottom)
        else:
            assert bottom < 0.5, (mu_t, bottom)


@pytest.mark.parametrize("engine", ENGINES)
@pytest.mark.parametrize("mu_t", [0.0, 0.06])
def test_rolling_forces_match_the_three_contact_equilibrium(engine, mu_t):
    """While rolling, forces at A, A', P match the quasi-static 3x3 balance (mu_s = 0).

    With a frictionless table the P force is vertical whatever P does, and A and A' slide
    along their edges, so the balance of the three contacts has one solution:
    ``toppling.rolling_multipliers`` (an independent brute-force solve).
    """
    from gripalign_opt.sim._scene import build_scene

    p = load_problem("fig11")
    d = example_design("fig12")
    r = 0.02
    sc = build_scene(p, d, offset_mm=0.0, mu_s=0.0, mu_t=mu_t, tip_radius=r)
    world = _world(engine, sc)
    weight = sc.mass * G_MM_S2
    checked = 0
    for target in (8.0, 12.0, 16.0):
        while math.degrees(world.state()["angle"]) < target:
            world.step(10)
        acc = {"A": np.zeros(2), "A_prime": np.zeros(2), "table": np.zeros(2)}
        n = int(round(0.04 / world.dt))   # average 40 ms: MuJoCo's point contacts chatter
        th = []
        slip = []
        for _ in range(n):
            world.step(1)
            f = world.contact_forces()
            assert "B" not in f and "B_prime" not in f
            for k in acc:
                acc[k] = acc[k] + f.get(k, 0.0)
            s = world.state()
            th.append(s["angle"])
            # slip of the part at A relative to the tip, along the edge direction
            slip.append(_slip_at_A(sc, s, p))
        theta = float(np.mean(th))
        side = 1.0 if np.mean(slip) > 0 else -1.0
        # rolling_multipliers works in the frame rotated about P: move P to the origin
        s = world.state()
        ref = _p_position(sc, s)
        dA = sc.jaws[0].offsets[0, 1] - ref[1]
        dAp = sc.jaws[1].offsets[0, 1] - ref[1]
        want = rolling_multipliers(p, theta, dAp, dA, 0.0, mu_t, side)
        got = np.array([np.hypot(*acc[k]) / n / weight for k in ("A", "A_prime", "table")])
        np.testing.assert_allclose(got, want, rtol=0.01, atol=0.002)
        checked += 1
    assert checked == 3


def _p_position(sc, s):
    from gripalign_opt.sim._scene import part_vertices

    return part_vertices(sc, s["pos"], s["angle"])[0]


def _slip_at_A(sc, s, p):
    from gripalign_opt.sim._scene import part_vertices

    W = part_vertices(sc, s["pos"], s["angle"])
    c = np.array([s["jaw_x"][1], sc.jaws[0].offsets[0, 1]])
    Wn = np.roll(W, -1, axis=0)
    e = Wn - W
    L = np.hypot(e[:, 0], e[:, 1])
    t = np.clip(np.einsum("ij,ij->i", c - W, e) / L ** 2, 0, 1)
    q = W + t[:, None] * e
    j = int(np.argmin(np.hypot(*(c - q).T)))
    ed = e[j] / L[j]
    rel = q[j] - s["pos"]
    v_part = s["vel"] + s["omega"] * np.array([-rel[1], rel[0]])
    v_tip = np.array([s["jaw_v"][1], 0.0])
    return float((v_part - v_tip) @ ed)


@pytest.mark.parametrize("engine", ENGINES)
def test_fig12_design_succeeds_at_zero_offset(engine):
    p = load_problem("fig11")
    d = example_design("fig12")
    f = p.friction
    samples = [(0.0, f.mu_t_min), (f.mu_s_max, f.mu_t_max), (f.mu_s_max, f.mu_t_min),
               (0.0, f.mu_t_max), (0.5 * f.mu_s_max, 0.5 * f.mu_t_max)]
    for mu_s, mu_t in samples:
        r = simulate(p, d, engine=engine, mu_s=mu_s, mu_t=mu_t)
        assert r.outcome == "success", (mu_s, mu_t, r)
        assert abs(r.final_theta_deg - p.theta_d_deg) < 0.2
        assert set(r.contacts) == {"A", "B", "A_prime", "B_prime"}
        assert r.held


@pytest.mark.parametrize("engine", ENGINES)
def test_invalid_designs_fail_as_expected(engine):
    p = load_problem("fig11")
    h = example_design("fig12").heights
    # A low on e2: it pushes the part up the wrong way (clockwise)
    low_A = Design.from_heights(p, 10.0, h["d_A_prime"], h["d_B"], h["d_B_prime"])
    # A' high on e_n: the squeeze holds the part down, it cannot roll
    high_Ap = Design.from_heights(p, h["d_A"], 40.0, h["d_B"], h["d_B_prime"])
    for seed in range(3):
        r = simulate(p, low_A, engine=engine, seed=seed)
        assert r.outcome == "wrong orientation" and r.final_theta_deg < -2.0, r
        r = simulate(p, high_Ap, engine=engine, seed=seed)
        assert r.outcome in ("jam", "no rotation") and r.final_theta_deg < 5.0, r
    # the model agrees that both fail
    assert not offset_response(p, low_A, 0.0).aligned
    assert not offset_response(p, high_Ap, 0.0).aligned


def test_model_stall_angle_when_B_prime_meets_first():
    """delta < 0: B' is met first; with mu_s at its bound the jaws stall there (the model)."""
    p = load_problem("fig11")
    d = example_design("fig12")
    m = offset_response(p, d, -2.0)
    assert m.first_contact == "B_prime"
    r = simulate(p, d, offset_mm=-2.0, mu_s=p.friction.mu_s_max, mu_t=p.friction.mu_t_max)
    assert r.outcome == "jam"
    assert r.final_theta_deg == pytest.approx(m.final_theta_deg, abs=0.2)


def test_simulate_rejects_bad_input():
    p = load_problem("fig11")
    d = example_design("fig12")
    with pytest.raises(GripAlignError, match="engine"):
        simulate(p, d, engine="bullet")
    with pytest.raises(GripAlignError, match="offset_mm"):
        simulate(p, d, offset_mm=float("nan"))
    with pytest.raises(GripAlignError, match="mu_t"):
        simulate(p, d, mu_s=0.1, mu_t=-0.1)
    with pytest.raises(GripAlignError, match="tip_radius"):
        simulate(p, d, tip_radius=0.0)


def test_result_to_dict_round_trips_through_json():
    import json

    p = load_problem("fig11")
    r = simulate(p, example_design("fig12"), mu_s=0.1, mu_t=0.05, trajectory=True)
    d = json.loads(json.dumps(r.to_dict()))
    assert d["outcome"] in OUTCOMES
    assert len(d["trajectory"]["t"]) == len(r.trajectory.t) > 10


def test_cli_simulate_and_sweep(tmp_path, capsys):
    import json

    from gripalign_opt.cli import main

    assert main(["simulate", "--example", "fig12", "--mu-s", "0.1", "--mu-t", "0.05",
                 "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["outcome"] == "success" and out["mu_s"] == 0.1
    # A' far too high: the model and the simulation agree it fails -> exit 1
    assert main(["simulate", "--example", "fig12", "--offset", "2.0", "--seed", "1"]) == 1
    assert "outcome: wrong orientation" in capsys.readouterr().out
    png = tmp_path / "sweep.png"
    assert main(["sweep", "--example", "fig12", "--trials", "2", "--offsets", "-0.25", "0.25",
                 "0.25", "--processes", "1", "--no-progress", "-o", str(png)]) == 0
    text = capsys.readouterr().out
    assert "simulated window" in text and png.stat().st_size > 1000
    with pytest.raises(SystemExit) as exc:   # argparse rejects an unknown engine
        main(["simulate", "--example", "fig12", "--engine", "bullet"])
    assert exc.value.code == 2


def test_cli_bad_input_exits_2(capsys):
    from gripalign_opt.cli import main

    assert main(["simulate"]) == 2
    assert "give a design file or --example" in capsys.readouterr().err
    assert main(["sweep", "--example", "fig12", "--trials", "0"]) == 2


def test_simulated_window_by_hand():
    from gripalign_opt.sim.sweep import default_offsets, simulated_window

    o = default_offsets(-1.0, 1.0, 0.5)
    assert o.tolist() == [-1.0, -0.5, 0.0, 0.5, 1.0]
    assert simulated_window(o, [1.0, 0.9, 1.0, 0.96, 1.0]) == (0.0, 1.0)
    assert simulated_window(o, [1.0, 1.0, 0.94, 1.0, 1.0]) is None
    assert simulated_window(o, [0.0, 1.0, 1.0, 1.0, 0.5]) == (-0.5, 0.5)


def test_sweep_in_two_processes_matches_the_single_trials():
    from gripalign_opt.sim.sweep import sweep

    p = load_problem("fig11")
    d = example_design("fig12")
    res = sweep(p, d, offsets=[-2.0, 0.0, 2.0], trials=3, processes=2, progress=False, seed=4)
    assert res.success_rate.tolist() == [0.0, 1.0, 0.0]
    assert res.window_mm == (0.0, 0.0)
    assert res.counts["jam"][0] == 3 and res.counts["wrong orientation"][2] == 3
    # the same trial in this process gives the same angle (deterministic engine)
    rng = np.random.default_rng(4)
    from gripalign_opt.sim import draw_friction

    ms, mt = draw_friction(p, rng)
    r = simulate(p, d, offset_mm=-2.0, mu_s=ms, mu_t=mt)
    assert r.final_theta_deg == pytest.approx(res.final_theta_deg[0, 0], abs=1e-9)
    assert "simulated window" in res.table()


def test_validate_small_model_against_simulation():
    """Small version of sim.validate: the model and the engine agree on Fig. 12 at three
    offsets, and on a handful of certified random designs at delta = 0."""
    from gripalign_opt.sim.validate import compare_random, compare_windows

    p = load_problem("fig11")
    (w,) = compare_windows([("fig12", p, example_design("fig12"))], offsets=[-2.0, 0.0, 0.25],
                           trials=2, processes=1, progress=False)
    assert w.model_aligned.tolist() == [False, True, True]
    assert w.sweep.success_rate.tolist() == [0.0, 1.0, 1.0]
    assert w.agreement_success == 1.0
    rc = compare_random(4, per_part=2, offsets=(0.0,), n_uncertified=2, processes=1,
                        progress=False, seed=3)
    d = rc.to_dict()
    assert d["n_designs"] == 4 and d["n_uncertified"] == 2
    conf = rc.confusion(0.0)
    assert sum(conf.values()) == 6
    assert conf["model ok, sim ok"] + conf["model ok, sim fails"] == 4


def test_engines_agree_on_fig12_offsets():
    """pymunk and MuJoCo, two independent engines, give the same outcome and angle."""
    p = load_problem("fig11")
    d = example_design("fig12")
    for delta, outcome in ((-1.0, "jam"), (0.25, "success")):
        a = simulate(p, d, offset_mm=delta, mu_s=0.1, mu_t=0.05, engine="pymunk")
        b = simulate(p, d, offset_mm=delta, mu_s=0.1, mu_t=0.05, engine="mujoco")
        assert a.outcome == b.outcome == outcome
        assert a.final_theta_deg == pytest.approx(b.final_theta_deg, abs=0.1)
        assert a.p_lift_mm == pytest.approx(b.p_lift_mm, abs=0.02)


def test_3d_model_at_zero_yaw_matches_the_planar_engines():
    """Experiment 2's 3D model: at yaw 0 it is the planar problem (same stall angles)."""
    p = load_problem("fig11")
    d = example_design("fig12")
    for delta in (-1.0, 0.0):
        a = simulate(p, d, offset_mm=delta, mu_s=0.1, mu_t=0.05, engine="mujoco")
        b = simulate(p, d, offset_mm=delta, mu_s=0.1, mu_t=0.05, engine="mujoco3d",
                     engine_options={"yaw_deg": 0.0})
        assert a.outcome == b.outcome
        assert a.final_theta_deg == pytest.approx(b.final_theta_deg, abs=0.1)
    # a yawed gripper still aligns Fig. 12 at 5 degrees (the paper: all 50 up to 10)
    r = simulate(p, d, mu_s=0.1, mu_t=0.05, engine="mujoco3d", engine_options={"yaw_deg": 5.0})
    assert r.outcome == "success"


def test_cli_yaw(capsys):
    from gripalign_opt.cli import main

    assert main(["simulate", "--example", "fig12", "--yaw", "3", "--mu-s", "0.1",
                 "--mu-t", "0.05"]) == 0
    assert "yaw +3.0°" in capsys.readouterr().out


def test_sweep_rejects_bad_input():
    from gripalign_opt.sim.sweep import sweep

    p = load_problem("fig11")
    d = example_design("fig12")
    with pytest.raises(GripAlignError, match="trials"):
        sweep(p, d, trials=0, progress=False)
    with pytest.raises(GripAlignError, match="offsets"):
        sweep(p, d, offsets=[], trials=1, progress=False)
    with pytest.raises(GripAlignError, match="processes"):
        sweep(p, d, offsets=[0.0], trials=1, processes=0, progress=False)
    with pytest.raises(GripAlignError, match="another problem"):
        sweep(load_problem("lever"), d, offsets=[0.0], trials=1, progress=False)


def test_wedge_jam_in_simulation():
    """A design that (15)-(16) pass and that jams at high friction: the jam angle is where a
    wedged, sticking equilibrium of A, A', P exists (an LP over the full friction cones),
    which the rolling condition (15) -- one sliding mode -- does not rule out, and which
    condition (15w) of the certificate now rejects (tests/test_wedge.py)."""
    from pathlib import Path

    from gripalign_opt import certify, load_design
    from gripalign_opt.sim.validate import wedge_equilibrium

    d = load_design(Path(__file__).parent / "data" / "sim_wedge_design.json")
    p = d.problem
    assert [c.name for c in certify(p, d, window=False).failed] == ["wedged jam (15w)"]
    angles = np.arange(0.5, 30.0, 0.5)
    wedged = [t for t in angles if wedge_equilibrium(p, d, t, 0.24, 0.151)]
    assert wedged and min(wedged) == pytest.approx(6.5) and max(wedged) == pytest.approx(9.5)
    assert not any(wedge_equilibrium(p, d, t, 0.0, 0.151) for t in angles)
    r = simulate(p, d, mu_s=0.24, mu_t=0.151)
    assert r.outcome == "jam" and min(wedged) - 0.5 <= r.final_theta_deg <= max(wedged) + 0.5
    assert simulate(p, d, mu_s=0.0, mu_t=0.151).outcome == "success"
    # the paper's design has no wedge anywhere on its way, even at the friction corner
    p11, d12 = load_problem("fig11"), example_design("fig12")
    f = p11.friction
    assert not any(wedge_equilibrium(p11, d12, t, f.mu_s_max, f.mu_t_max)
                   for t in np.arange(0.5, 25.0, 0.5))


def test_optimised_fig11_window_ends_agree_with_the_simulation(fig11_optimum):
    """The model's window of the optimised Fig. 11 design against pymunk, at its ends and
    just beyond (0.05 mm below, 0.1 mm above): every friction draw ends in theta_d (the
    part settles into it when lifted, for delta < 0) at both ends and none beyond.
    (20 draws per offset in both engines: formulations/simulation.md.)"""
    from gripalign_opt.sim.sweep import sweep

    d = fig11_optimum.design
    lo, hi = d.certificate.offset_window_mm
    assert lo <= -1.3 and hi >= 2.5   # the wide window: the claim has teeth
    r = sweep(d.problem, d, offsets=[lo - 0.05, lo, hi, hi + 0.1], trials=4, processes=1,
              progress=False, seed=0)
    assert r.settled_rate.tolist() == [0.0, 1.0, 1.0, 0.0], r.to_dict()["counts"]


def _tip_friction_to_hold(design: Design) -> float:
    """Smallest tip friction (to 1e-4) with which the four tips hold the lifted part, each
    jaw pushing ``jaw_force_weights`` part weights: an LP with friction cones (scipy),
    independent of the package's frictionless ``lift_forces``."""
    from scipy.optimize import linprog

    p = design.problem
    W = design.wrench()
    n, tau = W[:2].T, W[2]
    t = np.column_stack([-n[:, 1], n[:, 0]])          # unit tangents
    com = np.array([math.cos(p.theta_d) * p.com[0] - math.sin(p.theta_d) * p.com[1],
                    math.sin(p.theta_d) * p.com[0] + math.cos(p.theta_d) * p.com[1]])
    r = np.array([[design.tips[k].x, design.tips[k].z] for k in ("A", "A_prime", "B",
                                                                 "B_prime")]) - com
    tau_t = (r[:, 0] * t[:, 1] - r[:, 1] * t[:, 0]) / p.char_length

    def holds(mu: float) -> bool:
        # unknowns: normal forces c (4), tangential forces f (4); |f| <= mu c
        A_eq = np.zeros((4, 8))
        A_eq[0, :4], A_eq[0, 4:] = n[:, 0], t[:, 0]
        A_eq[1, :4], A_eq[1, 4:] = n[:, 1], t[:, 1]
        A_eq[2, :4], A_eq[2, 4:] = tau, tau_t
        A_eq[3, [0, 2]], A_eq[3, [4, 6]] = n[[0, 2], 0], t[[0, 2], 0]
        A_ub = np.vstack([np.hstack([-mu * np.eye(4), np.eye(4)]),
                          np.hstack([-mu * np.eye(4), -np.eye(4)])])
        res = linprog(np.zeros(8), A_ub=A_ub, b_ub=np.zeros(8), A_eq=A_eq,
                      b_eq=[0.0, 1.0, 0.0, -p.jaw_force_weights],
                      bounds=[(0, None)] * 4 + [(None, None)] * 4, method="highs")
        return res.status == 0

    lo, hi = 0.0, 1.0
    if holds(lo):
        return 0.0
    while hi - lo > 1e-4:
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if holds(mid) else (mid, hi)
    return hi


@pytest.mark.parametrize("engine", ENGINES)
def test_a_grasp_whose_tip_would_have_to_pull_slips_when_lifted(engine):
    """A lever design in form closure whose frictionless tips cannot hold it off the table
    at the jaw force (B would have to pull): the certificate rejects it ("held when
    lifted"), and in simulation it slips when lifted unless the tip friction is above what
    a friction-cone LP says it needs; a design of the same part whose tips all push holds
    without friction."""
    p = load_problem("lever")
    slips = Design.from_heights(p, 7.309, 4.74, 9.523, 19.285)
    holds = Design.from_heights(p, 6.879, 4.76, 9.543, 19.305)
    c = certify(p, slips)
    assert [x.name for x in c.failed] == ["held when lifted"] and c.closure_margin > 0
    assert certify(p, holds, window=False).valid
    assert offset_response(p, slips, 0.0).outcome == "slips when lifted"
    mu_need = _tip_friction_to_hold(slips)
    assert 0.02 < mu_need < p.friction.mu_t_max       # inside the bounds: friction decides
    assert _tip_friction_to_hold(holds) == 0.0
    mu_s = 0.1
    for mu_t, ok in ((0.0, False), (mu_need - 0.015, False), (mu_need + 0.015, True)):
        r = simulate(p, slips, engine=engine, mu_s=mu_s, mu_t=mu_t)
        assert r.success is ok, (mu_t, r)
        if not ok:   # B lets go as the part turns in the other three
            assert r.outcome == "shifted" and "B" not in r.lifted_contacts, r
    r = simulate(p, holds, engine=engine, mu_s=mu_s, mu_t=0.0)
    assert r.outcome == "success", r


@pytest.mark.parametrize("engine", ENGINES)
def test_below_zero_closing_squeezes_the_part_up_where_the_model_says(engine):
    """many_vertices' design of the optimiser before the squeeze check (model window then
    [-3.39, +2.845] mm): below about -0.35 mm closing lifts the part off the table along
    A, A', B' instead of stalling at B''s first contact, and it spins out; the model's
    check (offset_response.md item 5, delta < 0) says where."""
    p = load_problem("many_vertices")
    d = Design.from_heights(p, 34.6, 3.391, 20.899, 24.902)
    f = p.friction
    for delta, squeezed in ((-0.2, False), (-0.3, False), (-0.4, True), (-1.0, True)):
        model = offset_response(p, d, delta)
        assert (model.outcome == "squeezed up off the table") is squeezed, (delta, model)
        # (not aligned at -0.2 and -0.3 either: at mu_t_max three tips hold it short of
        # the pocket when lifted, the next test's case)
        r = simulate(p, d, engine=engine, offset_mm=delta, mu_s=0.5 * f.mu_s_max,
                     mu_t=0.5 * f.mu_t_max)
        assert r.settled is not squeezed, (delta, r)
        if squeezed:
            assert r.outcome == "ejected" and r.p_lift_mm > 5.0, (delta, r)


@pytest.mark.parametrize("engine", ENGINES)
def test_lifted_below_zero_the_part_settles_unless_three_tips_hold_it_short(engine):
    """many_vertices' design of the optimiser before the settling check (model window then
    [-0.935, +0.915] mm) at -0.5 mm: the jaws stall at B''s first contact, 18.96 deg
    (theta_d = 20).  Lifted, three tips with friction mu_t_max hold it there, short of the
    four-tip pocket, which the model now says (offset_response.md item 5, delta < 0);
    with little friction it slides into the pocket.  fig11's optimised design at -1 mm,
    which no three tips can hold, slides into the pocket even at mu_t_max."""
    p = load_problem("many_vertices")
    d = Design.from_heights(p, 39.982, 0.939, 30.015, 33.064)
    assert offset_response(p, d, -0.5).outcome == "held short of the pocket when lifted"
    f = p.friction
    for mu_t, settles in ((0.02, True), (f.mu_t_max, False)):
        r = simulate(p, d, engine=engine, offset_mm=-0.5, mu_s=0.5 * f.mu_s_max, mu_t=mu_t)
        assert r.held, (mu_t, r)
        assert (len(r.lifted_contacts) == 4 and abs(r.lifted_theta_deg - 20.0) < 0.1) \
            is settles, (mu_t, r)
    p = load_problem("fig11")
    d = Design.from_heights(p, 93.50, 1.70, 22.89, 101.94)
    assert offset_response(p, d, -1.0).alignment == "settled"
    r = simulate(p, d, engine=engine, offset_mm=-1.0, mu_s=0.5 * p.friction.mu_s_max,
                 mu_t=p.friction.mu_t_max)
    assert r.settled and len(r.lifted_contacts) == 4, r


@pytest.mark.parametrize("engine", ENGINES)
def test_above_zero_the_jaws_must_be_strong_enough_to_lift_the_part(engine):
    """tall_thin's design of the optimiser before the check (model window then [-5.035,
    +7.14] mm): above 0 A leaves at B's first contact and B' catches the part.  From
    +5.45 mm B' catches it past theta_d, and along path 2 the jaws would have to lift the
    part 1 mm while closing 0.06 mm: at S = 10 part weights they cannot do that work
    (offset_response.md item 5c), so the jaws stall on B, A', B' with P on the table and,
    lifted, the part slides out without tip friction.  At +5 B' catches it at theta_d,
    where closing 0.13 mm per mm of rise is enough: it rises into the pocket."""
    p = load_problem("tall_thin")
    d = Design.from_heights(p, 52.899, 5.345, 12.053, 44.791)
    f = p.friction
    m = offset_response(p, d, 5.0)
    assert m.aligned, m
    r = simulate(p, d, engine=engine, offset_mm=5.0, mu_s=0.5 * f.mu_s_max, mu_t=0.0)
    assert r.success and len(r.lifted_contacts) == 4, r
    m = offset_response(p, d, 6.0)
    assert m.outcome == "too weak to lift it into the pocket", m
    r = simulate(p, d, engine=engine, offset_mm=6.0, mu_s=0.5 * f.mu_s_max, mu_t=0.0)
    assert r.outcome == "dropped" and set(r.contacts) == {"B", "A_prime", "B_prime"}, r
    assert r.final_theta_deg == pytest.approx(m.final_theta_deg, abs=0.2)


@pytest.mark.parametrize("engine", ENGINES)
def test_lifted_from_a_catch_three_tips_can_hold_the_part_short(engine):
    """A tall_thin design of the sampler (k = 8) below 0: B' meets the part at theta_d, A'
    leaves and B catches it at B's first contact (12.64 deg at -1 mm, 13.27 at -2).
    Lifted, the part drops along path 2 (A and B on the right jaw, B' on the left) into
    the pocket, unless three tips with friction hold it there: at mu_t_max they do, which
    the model now says (offset_response.md item 5, "Lifted from a catch"); with little
    friction it slides into the four-tip pocket at theta_d."""
    p = load_problem("tall_thin")
    d = Design.from_heights(p, 58.8178, 17.0327, 18.5015, 33.1033)
    f = p.friction
    for delta in (-1.0, -2.0):
        model = offset_response(p, d, delta)
        assert model.outcome == "held short of the pocket when lifted", (delta, model)
        for mu_t, settles in ((0.01, True), (f.mu_t_max, False)):
            r = simulate(p, d, engine=engine, offset_mm=delta, mu_s=0.5 * f.mu_s_max,
                         mu_t=mu_t)
            assert set(r.contacts) == {"A", "B", "B_prime"}, (delta, mu_t, r)
            assert r.final_theta_deg == pytest.approx(model.final_theta_deg, abs=0.1)
            assert (len(r.lifted_contacts) == 4
                    and abs(r.lifted_theta_deg - p.theta_d_deg) < 0.1) is settles, r


@pytest.mark.parametrize("engine", ENGINES)
def test_below_zero_a_caught_part_is_squeezed_up_where_the_model_says(engine):
    """tall_thin's design of the optimiser before the check (model window then
    [-8.04, +9.98] mm): A' leaves at B''s first contact and B catches the part; from
    -3 mm the table would have to pull at the catch (frictionless balance,
    offset_response.md item 5, delta < 0).  Without tip friction the simulation ejects
    the part there and settles it at -2 mm; with friction it holds (the model judges the
    worst friction of the box, mu_t = 0 here)."""
    p = load_problem("tall_thin")
    d = Design.from_heights(p, 50.783, 8.045, 12.053, 36.625)
    f = p.friction
    assert f.mu_t_min == 0.0
    for delta, squeezed in ((-2.0, False), (-5.0, True)):
        model = offset_response(p, d, delta)
        assert (model.outcome == "squeezed up off the table") is squeezed, (delta, model)
        r = simulate(p, d, engine=engine, offset_mm=delta, mu_s=0.5 * f.mu_s_max, mu_t=0.0)
        assert r.settled is not squeezed, (delta, r)
        if squeezed:
            assert r.outcome == "ejected", r
        else:
            assert set(r.contacts) == {"A", "B", "B_prime"}, r
            assert r.final_theta_deg == pytest.approx(model.final_theta_deg, abs=0.1)
    r = simulate(p, d, engine=engine, offset_mm=-5.0, mu_s=0.5 * f.mu_s_max,
                 mu_t=0.5 * f.mu_t_max)
    assert r.settled, r


@pytest.mark.parametrize("engine", ENGINES)
def test_below_zero_the_jaw_mate_leaves_and_the_other_fixturing_tip_catches(engine):
    """tall_thin's design of the optimiser before the check (model window then
    [-14.24, +14.235] mm): below 0 B' meets the part at theta_d = 12 deg whatever the
    offset, and A' would have to pull in the frictionless balance with P on the table, so
    A' leaves and the part turns on until B touches, at B's first contact at that offset
    (offset_response.md item 5, delta < 0): within tol at -2.5 mm (13.77 deg; lifted, it
    drops into the pocket), past it at -3.2 (14.27 > 14 deg)."""
    p = load_problem("tall_thin")
    d = Design.from_heights(p, 57.762, 14.242, 21.06, 34.504)
    f = p.friction
    for delta, caught in ((-2.5, True), (-3.2, False)):
        model = offset_response(p, d, delta)
        assert model.first_contact == "B_prime" and model.theta_1_deg == pytest.approx(12.0)
        assert model.aligned is caught, (delta, model)
        if not caught:
            assert model.outcome == "A' leaves after first contact", model
        r = simulate(p, d, engine=engine, offset_mm=delta, mu_s=0.5 * f.mu_s_max,
                     mu_t=0.5 * f.mu_t_max)
        assert set(r.contacts) == {"A", "B", "B_prime"}, (delta, r)
        assert r.settled is caught, (delta, r)
        if caught:
            assert r.final_theta_deg == pytest.approx(model.final_theta_deg, abs=0.1)
            assert len(r.lifted_contacts) == 4
        else:
            assert r.outcome == "wrong orientation", r


# Above 0, where F's jaw-mate leaves after the first contact and F2 misses the part at
# that shift (offset_response.md items 5d and 5d''): three fig11 designs, the optimiser's
# (its heights as input) inside its window, with the polish's first step at 0.2 mm and
# at 0.3 mm (5d's holes at +0.905 … +0.920 and +1.220 … +1.235 mm), the latter with d_A'
# 0.05 mm lower (5d's band +1.220 … +1.600, which cut its window to +1.215), and one of
# the sampler's (k = 8) 0.3 mm past the top end that 5d sets.  The two-tip path (5d'')
# catches the part in the first three (and in a fourth, sampled design below); the
# sampled one of 5d has no two-tip balance.
_TWO_TIP_CASES = [((93.49992, 1.70102, 22.89228, 101.93848), 0.91),
                  ((93.49992, 1.50102, 22.89228, 101.53848), 1.23),
                  ((93.49992, 1.45102, 22.89228, 101.53848), 1.40),
                  # a sampled design (k = 8) whose window the two-tip path widens from
                  # [-0.995, +1.075] to [-0.995, +4.915]: the middle of the new range
                  ((87.1356, 3.3583, 28.7638, 85.6085), 3.0)]
_LEAVE_CASES = [((92.2652, 3.3583, 41.0613, 93.8823), 1.325)]


@pytest.mark.parametrize("engine", ENGINES)
@pytest.mark.parametrize("heights,delta", _TWO_TIP_CASES + _LEAVE_CASES)
@pytest.mark.parametrize("tip_radius", [0.5, 0.1])
def test_above_zero_after_the_jaw_mate_leaves_the_part_still_reaches_the_pocket(
        engine, heights, delta, tip_radius):
    """At every corner of the friction box the part ends in the four-tip pocket at theta_d
    (the strict reading of aligned), in both engines, with the default round tips and with
    nearly point tips (the model's): not the tips' reach."""
    p = load_problem("fig11")
    d = Design.from_heights(p, *heights)
    f = p.friction
    for mu_s in (0.0, f.mu_s_max):
        for mu_t in (f.mu_t_min, f.mu_t_max):
            r = simulate(p, d, engine=engine, offset_mm=delta, mu_s=mu_s, mu_t=mu_t,
                         tip_radius=tip_radius)
            assert r.success and len(r.lifted_contacts) == 4, (mu_s, mu_t, r)
            assert r.lifted_theta_deg == pytest.approx(p.theta_d_deg, abs=0.1), r


@pytest.mark.parametrize("heights,delta", _TWO_TIP_CASES)
def test_above_zero_the_two_tip_path_agrees_with_the_simulation(heights, delta):
    """Where the simulation reaches the pocket (the test above) the model says aligned,
    strictly: A leaves (at mu_t = 0), B' misses the part at that shift, and the two-tip
    path of B and A' lifts the part into B''s reach (5d'')."""
    p = load_problem("fig11")
    m = offset_response(p, Design.from_heights(p, *heights), delta)
    assert m.aligned and m.alignment == "strict", m


@pytest.mark.xfail(strict=True, raises=AssertionError,
                   reason="no two-tip balance carries this part to B' (offset_response.md "
                          "item 5d''): the model stays conservative where the simulated "
                          "part turns past tol and back")
@pytest.mark.parametrize("heights,delta", _LEAVE_CASES)
def test_above_zero_the_model_agrees_with_the_simulation_after_the_jaw_mate_leaves(
        heights, delta):
    """Where the simulation reaches the pocket (the test above) the model should say
    aligned.  It says "A leaves after first contact": 5d judges B''s catch at the shift
    where A left, and the two-tip path has no balance past A's leaving point."""
    p = load_problem("fig11")
    m = offset_response(p, Design.from_heights(p, *heights), delta)
    assert m.aligned, m


def _crash_part():
    from gripalign_opt.problem import Problem

    p = Problem.from_spec({
        "vertices": [[47.14291617193848, 0.0], [66.02610696629019, 53.12359259404052],
                     [-5.933978323005864, 54.651076478577735],
                     [-22.114796579041613, 54.91488148513061],
                     [-21.22601287879768, 51.11994195310826], [0.0, 0.0]],
        "com": [21.25998749640188, 30.107304643939482], "theta_d_deg": 26.205737074670957,
        "alpha_s_max_deg": 13.419461362341465,
        "alpha_t_deg": [1.8028754084309517, 1.9663923977212372],
        "clearance": 1.1709185013447894, "resting_edge": 6, "name": "part"})
    d = Design.from_heights(p, 51.801087150493814, 4.655107880427327, 39.87312380402237,
                            69.78820916325422)
    return p, d


def test_mujoco_multi_contact_on_a_random_part_agrees_with_pymunk():
    """This random part's design, with MuJoCo's multi-contact on (its default since 4):
    4.0.1 aborts a step ("4 contacts, expected at most 2 from pairMaxContact", a capsule tip
    on the mesh) and ``simulate`` reruns it single-contact; 4.2 runs, but the pins chatter
    (0.02 deg, 0.01 mm) and a stall judged on velocities never came.  Either way the
    outcome agrees with pymunk's."""
    from gripalign_opt.sim._mujoco import MujocoWorld, multiccd_abort
    from gripalign_opt.sim._scene import build_scene

    p, d = _crash_part()
    mu_t = p.friction.mu_t_min
    # the abort itself, with multi-contact on (MuJoCo 4.0.1): the reason for the rerun; a
    # MuJoCo that no longer aborts here needs no rerun, and any other error is a failure
    scene = build_scene(p, d, offset_mm=0.0, mu_s=0.0, mu_t=mu_t, tip_radius=0.5,
                        thickness=10.0, density=2.7e-3, force_weights=p.jaw_force_weights,
                        speed=10.0)
    try:
        MujocoWorld(scene).step(20_000)
    except Exception as exc:  # noqa: BLE001  (MuJoCo's FatalError, by name)
        assert multiccd_abort(exc), exc
    r = simulate(p, d, engine="mujoco", mu_s=0.0, mu_t=mu_t)
    q = simulate(p, d, engine="pymunk", mu_s=0.0, mu_t=mu_t)
    assert r.outcome == q.outcome == "success", (r, q)
    assert r.final_theta_deg == pytest.approx(q.final_theta_deg, abs=0.5)


def test_a_multi_contact_abort_is_rerun_single_contact(monkeypatch):
    """Where MuJoCo aborts a multi-contact step (as 4.0.1 does on the part above), the
    trial runs again single-contact and gives that run's result; other errors propagate."""
    from gripalign_opt.sim import _mujoco

    class FatalError(Exception):   # MuJoCo's, by name
        pass

    p, d = _crash_part()
    mu_t = p.friction.mu_t_min
    single = simulate(p, d, engine="mujoco", mu_s=0.0, mu_t=mu_t,
                      engine_options={"multiccd": False})
    step = _mujoco.MujocoWorld.step

    def aborting(self, n=1):
        if 'multiccd="disable"' not in self.xml:
            raise FatalError("mj_collision: 4 contacts, expected at most 2 from pairMaxContact")
        return step(self, n)

    monkeypatch.setattr(_mujoco.MujocoWorld, "step", aborting)
    r = simulate(p, d, engine="mujoco", mu_s=0.0, mu_t=mu_t)
    assert (r.outcome, r.final_theta_deg) == (single.outcome, single.final_theta_deg)
    monkeypatch.setattr(_mujoco.MujocoWorld, "step",
                        lambda self, n=1: (_ for _ in ()).throw(FatalError("other")))
    with pytest.raises(FatalError):
        simulate(p, d, engine="mujoco", mu_s=0.0, mu_t=mu_t)


# 5d's catch past tol (formulations/offset_response.md, item 5d): a sampled fig11 design
# whose top end went from +0.725 to +6.495 mm with it, at +3.61 mm; and the near_theta_c
# design where a catch past tol followed by a stall on path 2 is not trusted
_PAST_TOL_CATCH = ("fig11", (89.70041763779423, 3.3583357158305915, 28.763847636258575,
                             77.33469357847645), 3.61)
_PAST_TOL_STALL = ("near_theta_c", (63.20051885040507, 3.2334640568279376, 56.29872605742386,
                                    75.53381236166486), 1.055)


@pytest.mark.parametrize("engine", ENGINES)
def test_a_catch_past_tol_that_ends_in_the_pocket_is_aligned_in_both(engine):
    """The model says aligned (strict), and the engine ends in the four-tip pocket at every
    corner of the friction box."""
    name, heights, delta = _PAST_TOL_CATCH
    p = load_problem(name)
    d = Design.from_heights(p, *heights)
    m = offset_response(p, d, delta)
    assert m.aligned and m.strict, m
    f = p.friction
    for mu_s in (0.0, f.mu_s_max):
        for mu_t in (f.mu_t_min, f.mu_t_max):
            r = simulate(p, d, engine=engine, offset_mm=delta, mu_s=mu_s, mu_t=mu_t)
            assert len(r.lifted_contacts) == 4, (mu_s, mu_t, r)
            assert r.lifted_theta_deg == pytest.approx(p.theta_d_deg, abs=0.1), r


@pytest.mark.parametrize("engine", ENGINES)
def test_a_catch_past_tol_then_a_stall_is_not_trusted(engine):
    """The model says not aligned, and at mu_t_max the engine ends outside the tolerance
    (27.6-27.9 deg; theta_d + tol = 27.5), where the model's path 2 would have stalled at
    26.95 deg."""
    name, heights, delta = _PAST_TOL_STALL
    p = load_problem(name)
    d = Design.from_heights(p, *heights)
    assert not offset_response(p, d, delta).aligned
    r = simulate(p, d, engine=engine, offset_mm=delta, mu_s=0.0, mu_t=p.friction.mu_t_max)
    assert not r.success and not r.lifted_within_tolerance, r
