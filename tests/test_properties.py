"""Property tests on random convex parts: mirror, scale, input frame and vertex order."""

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from gripalign_opt import Design, certify
from gripalign_opt._random import random_design, random_problem
from gripalign_opt.problem import Problem
from gripalign_opt.sampler import sample_designs

SETTINGS = settings(max_examples=12, deadline=None,
                    suppress_health_check=[HealthCheck.too_slow])


def _case(seed):
    """A random part with, when the sampler finds one, a valid design; else a random one."""
    rng = np.random.default_rng(seed)
    p = random_problem(rng)
    res = sample_designs(p, 3, rank=False, progress=False)
    d = res.designs[int(rng.integers(len(res.designs)))] if res.designs else random_design(p, rng)
    return p, d


def _same_design(p2, d):
    h = d.heights
    return Design.from_heights(p2, h["d_A"], h["d_A_prime"], h["d_B"], h["d_B_prime"])


def _compare(a, b, scale=1.0):
    assert a.valid == b.valid
    for ca, cb in zip(a.conditions, b.conditions):
        assert ca.name == cb.name and ca.ok == cb.ok
        if not (math.isfinite(ca.slack) and math.isfinite(cb.slack)):
            assert ca.slack == cb.slack
            continue
        f = scale if ca.unit in ("mm", "mm/deg") else 1.0
        assert cb.slack == pytest.approx(f * ca.slack, rel=1e-6, abs=1e-7 * max(1.0, f))
    if a.offset_window_mm is not None:
        assert b.offset_window_mm == pytest.approx(tuple(scale * x for x in a.offset_window_mm),
                                                   abs=0.006 * max(1.0, scale) + 1e-9)


@SETTINGS
@given(st.integers(0, 10_000))
def test_mirror_task_gives_the_same_certificate(seed):
    p, d = _case(seed)
    spec = p.to_dict()
    spec.update(vertices=[[-x, z] for x, z in spec["vertices"]], com=[-spec["com"][0], spec["com"][1]],
                direction="cw" if spec.get("direction", "ccw") == "ccw" else "ccw")
    pm = Problem.from_spec(spec)
    assert np.allclose(pm.vertices, p.vertices) and pm.frame.mirrored != p.frame.mirrored
    a = certify(p, d, window=False)
    _compare(a, certify(pm, _same_design(pm, d), window=False))


@SETTINGS
@given(st.integers(0, 10_000), st.floats(0.3, 4.0))
def test_scaling_scales_lengths_not_angles(seed, s):
    p, d = _case(seed)
    ps = p.scaled(s)
    h = d.heights
    ds = Design.from_heights(ps, *(s * h[k] for k in ("d_A", "d_A_prime", "d_B", "d_B_prime")))
    a, b = certify(p, d, window=False), certify(ps, ds, window=False)
    _compare(a, b, scale=s)
    assert b.closure_margin == pytest.approx(a.closure_margin, abs=1e-9)


@SETTINGS
@given(st.integers(0, 10_000), st.floats(-math.pi, math.pi), st.integers(0, 11),
       st.booleans())
def test_input_frame_and_vertex_order_do_not_matter(seed, angle, start, reverse):
    p, d = _case(seed)
    R = np.array([[math.cos(angle), -math.sin(angle)], [math.sin(angle), math.cos(angle)]])
    V = p.vertices @ R.T + [13.0, -4.0]
    com = R @ p.com + [13.0, -4.0]
    n = p.n
    order = [(start + i) % n for i in range(n)]
    if reverse:
        order = order[::-1]
    # the resting edge e1 = v1 -> v2 of the canonical part, as an edge of the new list
    pos = {v: i for i, v in enumerate(order)}
    i0, i1 = pos[0], pos[1]
    k = i0 if (i0 + 1) % n == i1 else i1
    spec = dict(p.to_dict(), vertices=V[order].tolist(), com=com.tolist(), resting_edge=k + 1,
                direction="ccw")
    p2 = Problem.from_spec(spec)
    assert np.allclose(p2.vertices, p.vertices, atol=1e-9)
    _compare(certify(p, d, window=False), certify(p2, _same_design(p2, d), window=False))


def test_window_invariance_on_sampled_designs():
    """The window (not only the verdicts) under mirror and scale, for a few valid designs."""
    n = 0
    for seed in range(40):
        p, d = _case(seed)
        a = certify(p, d)
        if not a.valid:
            continue
        ps = p.scaled(2.0)
        h = d.heights
        ds = Design.from_heights(ps, *(2 * h[k] for k in ("d_A", "d_A_prime", "d_B", "d_B_prime")))
        _compare(a, certify(ps, ds), scale=2.0)
        n += 1
        if n == 4:
            break
    assert n == 4


def _valid_cases(n):
    """The first ``n`` random parts (seeds 0, 1, ...) with a sampled design that certifies."""
    out = []
    for seed in range(200):
        rng = np.random.default_rng(seed)
        p = random_problem(rng)
        res = sample_designs(p, 3, rank=False, progress=False)
        if not res.designs:
            continue
        d = res.designs[int(rng.integers(len(res.designs)))]
        a = certify(p, d)
        if a.valid:
            out.append((p, d, a))
            if len(out) == n:
                return out
    raise AssertionError("too few random parts with a valid design")


@pytest.mark.parametrize("s", [0.1, 0.25])
def test_window_of_a_small_part_is_the_full_size_window_scaled(s):
    """Quasi-static statics is scale-free, so a part scaled by s has the window scaled by s.
    The model's steps are lengths; it judges parts below offset.MODEL_LENGTH_MM on a copy
    scaled up to that size, and its fold test is a rate, so the two agree to the lattice
    of the small part (0.005 mm there, 0.005 / s mm at full size).  Before, 7 of these 24
    cases differed by up to 1.9 mm at full size."""
    cases = _valid_cases(12)
    bad = []
    for p, d, a in cases:
        ps = p.scaled(s)
        b = certify(ps, _scaled_design(ps, d, s))
        assert b.valid
        err = max(abs(x / s - y) for x, y in zip(b.offset_window_mm, a.offset_window_mm))
        if err > 0.006 / s:
            bad.append((round(p.char_length, 1), a.offset_window_mm, b.offset_window_mm))
    assert not bad, bad


def _scaled_design(ps, d, s):
    h = d.heights
    return Design.from_heights(ps, *(s * h[k] for k in ("d_A", "d_A_prime", "d_B", "d_B_prime")))
