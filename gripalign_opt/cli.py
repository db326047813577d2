"""The ``gripalign`` command line tool.

Exit codes: 0 success (for ``check``: the design is valid), 1 an invalid design,
2 bad input (a one-line message on stderr).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from typing import Sequence

from .errors import GripAlignError

DEFAULT_PART = "fig11"


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="gripalign",
        description="Design and check self-aligning gripper jaws (Zhang & Goldberg 2002). "
                    "Units: mm and degrees.")
    sub = ap.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True

    p = sub.add_parser("parts", help="list the embedded parts")
    p.add_argument("--json", action="store_true", help="print JSON")

    p = sub.add_parser("info", help="critical angles and edges of a part")
    p.add_argument("part", nargs="?", default=DEFAULT_PART,
                   help=f"part file (.toml/.json) or embedded name (default {DEFAULT_PART})")
    p.add_argument("--json", action="store_true", help="print JSON")

    p = sub.add_parser("check", help="certify a design file")
    p.add_argument("design", nargs="?", help="design JSON file (self-contained)")
    p.add_argument("--example", metavar="NAME", help="check an embedded example design (fig12)")
    p.add_argument("--json", action="store_true", help="print the certificate as JSON")
    p.add_argument("--no-window", action="store_true", help="skip the offset window")
    p.add_argument("-o", "--output", metavar="FILE",
                   help="write the design with its certificate to FILE")
    p = sub.add_parser("design", help="compute jaw designs for a part")
    p.add_argument("part", nargs="?", default=DEFAULT_PART,
                   help=f"part file (.toml/.json) or embedded name (default {DEFAULT_PART})")
    p.add_argument("--method", choices=("optimize", "sample", "both"), default="optimize",
                   help="optimize: the robust NLP + closure LP (default); sample: the paper's "
                        "exhaustive sampler; both: the optimised design and the sampler's best")
    p.add_argument("--k", type=int, default=10,
                   help="sample points per edge for the sampler (default 10)")
    p.add_argument("--top", type=int, default=10, help="designs shown in the table (default 10)")
    p.add_argument("--target-mm", type=float, default=None, metavar="MM",
                   help="optimiser: a window half-width that is enough (mm); it stops "
                        "searching once reached (default: as wide as it finds)")
    p.add_argument("--no-rank", action="store_true",
                   help="skip the offset windows (faster); rank by margin_mm")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="sampler: threads for the search, the certificate and the ranking "
                        "(default: the usable cores, at most 4)")
    p.add_argument("--json", action="store_true", help="print JSON instead of the table")
    p.add_argument("-o", "--output", metavar="FILE", help="write all solutions to FILE (JSON)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")

    p = sub.add_parser("compare", help="the optimised design against the sampler's best at "
                                       "several k, by one certificate")
    p.add_argument("part", nargs="?", default=DEFAULT_PART,
                   help=f"part file (.toml/.json) or embedded name (default {DEFAULT_PART})")
    p.add_argument("--ks", type=int, nargs="+", default=[5, 10, 20, 40], metavar="K",
                   help="sampler k values (default 5 10 20 40)")
    p.add_argument("--json", action="store_true", help="print JSON instead of the table")
    p.add_argument("-o", "--output", metavar="FILE", help="write the comparison to FILE (JSON)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")

    p = sub.add_parser("map", help="alignability map: the best window for each theta_d")
    p.add_argument("part", nargs="?", default=DEFAULT_PART,
                   help=f"part file (.toml/.json) or embedded name (default {DEFAULT_PART})")
    p.add_argument("--n", type=int, default=16, help="number of theta_d values (default 16)")
    p.add_argument("--json", action="store_true", help="print JSON instead of the table")
    p.add_argument("-o", "--output", metavar="FILE", help="write the map to FILE (JSON)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")

    p = sub.add_parser("bench", help="benchmark the sampler (ratios measured in one run)")
    p.add_argument("--quick", action="store_true", help="a short run (small k)")
    p.add_argument("--match-k", type=int, nargs="+", metavar="K",
                   help="also rank the sampler on fig11 at these k for the optimiser's "
                        "equal-quality ratio (fig11 matches at k = 80: ~100 s, 5 GB)")

    from .cli_viz import add_parsers as add_viz_parsers  # plot, export
    add_viz_parsers(sub)
    from .sim.cli import add_subcommands  # physics check (issue 5): simulate, sweep
    add_subcommands(sub)
    return ap


def _cmd_parts(args: argparse.Namespace) -> int:
    from .problem import embedded_parts, load_problem

    rows = []
    for name in embedded_parts():
        p = load_problem(name)
        rows.append({"name": name, "n": p.n, "theta_d_deg": p.theta_d_deg,
                     "notes": p.spec.get("notes", "")})
    if args.json:
        print(json.dumps(rows, indent=2))
        return 0
    w = max(len(r["name"]) for r in rows)
    print(f"{'part':<{w}}  edges  theta_d  notes")
    for r in rows:
        print(f"{r['name']:<{w}}  {r['n']:>5}  {r['theta_d_deg']:6.1f}°  {r['notes']}")
    return 0


def _info(problem) -> dict:
    from .geometry import visible_edges

    vis = visible_edges(problem, problem.theta_d)[0]
    lo, hi = problem.friction.alpha_t
    edges = []
    for i in range(problem.n):
        a, b = problem.vertices[i], problem.vertices[(i + 1) % problem.n]
        edges.append({"edge": i + 1, "from": a.tolist(), "to": b.tolist(),
                      "length_mm": float(problem.lengths[i]),
                      "psi_deg": math.degrees(float(problem.psi[i])),
                      "visible_at_theta_d": bool(vis[i])})
    return {
        "name": problem.name,
        "theta_d_deg": problem.theta_d_deg,
        "theta_C_deg": math.degrees(problem.theta_C),
        "theta_l_deg": math.degrees(problem.theta_l),
        "theta_E_deg_worst": math.degrees(problem.theta_C),
        "theta_m_deg": math.degrees(min(problem.theta_C, math.pi - problem.omega - hi)),
        "omega_deg": math.degrees(problem.omega),
        "eta_deg": math.degrees(problem.eta),
        "rho_mm": problem.rho,
        "com": problem.com.tolist(),
        "alpha_s_max_deg": math.degrees(problem.friction.alpha_s_max),
        "alpha_t_deg": [math.degrees(lo), math.degrees(hi)],
        "clearance_mm": problem.clearance,
        "mirrored": problem.frame.mirrored,
        "edges": edges,
        "dropped_vertices": [list(v) for v in problem.dropped_vertices],
    }


def _cmd_info(args: argparse.Namespace) -> int:
    from .problem import load_problem

    p = load_problem(args.part)
    d = _info(p)
    if args.json:
        print(json.dumps(d, indent=2))
        return 0
    print(f"part {d['name']}: {p.n} edges, rotate {d['theta_d_deg']:.2f}° "
          f"{'clockwise (solved on the mirror image)' if d['mirrored'] else 'counter-clockwise'}")
    print(f"  omega = {d['omega_deg']:.2f}°, eta = {d['eta_deg']:.2f}°, rho = {d['rho_mm']:.2f} mm")
    print(f"  theta_C = {d['theta_C_deg']:.2f}°  (COM above P; worst-case theta_E, since mu_s = 0 "
          f"is in the bounds)")
    print(f"  theta_l = {d['theta_l_deg']:.2f}°  (e_n reaches the table)")
    print(f"  theta_m = {d['theta_m_deg']:.2f}°;  theta_T depends on d_A' (see `check`)")
    print(f"  friction: alpha_s in [0, {d['alpha_s_max_deg']:.2f}]°, alpha_t in "
          f"[{d['alpha_t_deg'][0]:.2f}, {d['alpha_t_deg'][1]:.2f}]°; clearance {p.clearance:g} mm")
    print("  edge  from               to                 length   psi     at theta_d")
    for e in d["edges"]:
        side = "visible (A, B)" if e["visible_at_theta_d"] else "invisible (B')"
        if e["edge"] == p.n:
            side += ", A' on e_n"
        fa = f"({e['from'][0]:.2f}, {e['from'][1]:.2f})"
        fb = f"({e['to'][0]:.2f}, {e['to'][1]:.2f})"
        print(f"  e{e['edge']:<3} {fa:<18} {fb:<18} {e['length_mm']:7.2f}  {e['psi_deg']:6.1f}°  "
              f"{side}")
    return 0


def _print_certificate(design, cert) -> None:
    print(f"design ({design.method}) for part {design.problem.name}: "
          f"{'VALID' if cert.valid else 'INVALID'}")
    for role, dist in design.snapped.items():
        if dist > 1e-9:
            print(f"  snapped {role} by {dist:.3f} mm onto e{design.tips[role].edge}")
    print("  tips at theta_d (canonical frame, mm):")
    for role, c in design.tips.items():
        print(f"    {role:<8} x = {c.x:8.3f}  z = {c.z:8.3f}  on e{c.edge}, w = {c.w:.3f}")
    o = design.offsets
    print(f"  jaw offsets: x_AB = {o['x_AB']:.3f} mm, x_A'B' = {o['x_A_prime_B_prime']:.3f} mm")
    t = cert.tightest
    where = f" at theta = {t.theta_deg:.2f}°" if t.theta_deg is not None else ""
    label = "first failure" if not cert.valid else "tightest condition"
    print(f"  {label}: {t.name}{where}, slack {t.slack:.3f} {t.unit}")
    print(f"  margin_mm = {cert.margin_mm:.3f}, closure_margin = {cert.closure_margin:.4f}")
    if cert.offset_window_mm is not None:
        lo, hi = cert.offset_window_mm
        print(f"  offset window = [{lo:.2f}, {hi:.2f}] mm, half-width {cert.half_width_mm:.2f} mm")
    print("  conditions:")
    for c in cert.conditions:
        at = f" at {c.theta_deg:.2f}°" if c.theta_deg is not None else ""
        print(f"    [{'ok' if c.ok else 'FAIL'}] {c.name:<22} slack {c.slack:10.3f} {c.unit:<6}{at}")


def _cmd_check(args: argparse.Namespace) -> int:
    from .certificate import certify
    from .design import example_design, load_design

    if (args.design is None) == (args.example is None):
        raise GripAlignError("check: give a design file or --example NAME (one of them)")
    design = example_design(args.example) if args.example else load_design(args.design)
    cert = certify(design.problem, design, window=not args.no_window)
    design = design.with_certificate(cert)
    if args.output:
        design.save(args.output)
    if args.json:
        print(json.dumps(design.to_dict()["certificate"], indent=2))
    else:
        _print_certificate(design, cert)
    return 0 if cert.valid else 1


def _design_row(rank: int, d) -> str:
    c = d.certificate
    h, o = d.heights, d.offsets
    win = c.offset_window_mm or (float("nan"), float("nan"))
    return (f"{rank:>4}  {c.half_width_mm:6.2f}  [{win[0]:6.2f}, {win[1]:5.2f}]  {c.margin_mm:7.3f}  "
            f"{c.closure_margin:7.4f}  {h['d_A']:7.2f} {h['d_A_prime']:7.2f} {h['d_B']:7.2f} "
            f"{h['d_B_prime']:7.2f}  {o['x_AB']:7.2f} {o['x_A_prime_B_prime']:7.2f}")


def _write_json(path: str, data) -> None:
    with open(path, "w", encoding="utf-8") as fh:
        json.dump(data, fh, indent=1)
        fh.write("\n")


def _print_design(design) -> None:
    c = design.certificate
    h, o = design.heights, design.offsets
    print("  tip       height d [mm]   contact at theta_d (canonical frame, mm)")
    names = {"A": "d_A", "A_prime": "d_A_prime", "B": "d_B", "B_prime": "d_B_prime"}
    for role, t in design.tips.items():
        print(f"  {role:<8}  {h[names[role]]:13.3f}   x = {t.x:8.3f}  z = {t.z:8.3f}  "
              f"on e{t.edge}, w = {t.w:.3f}")
    print(f"  jaw offsets: x_AB = {o['x_AB']:.3f} mm, x_A'B' = {o['x_A_prime_B_prime']:.3f} mm")
    lo, hi = c.offset_window_mm
    print(f"  offset window [{lo:+.3f}, {hi:+.3f}] mm (half-width {c.half_width_mm:.3f} mm), "
          f"margin_mm {c.margin_mm:.3f}, closure_margin {c.closure_margin:.4f}; "
          f"certified {'VALID' if c.valid else 'INVALID'}")


def _workers(args: argparse.Namespace) -> int | None:
    if args.workers is not None and args.workers < 1:
        raise GripAlignError(f"--workers: must be >= 1, got {args.workers}")
    return args.workers


def _cmd_design(args: argparse.Namespace) -> int:
    if args.method == "sample":
        return _cmd_sample(args)
    from .offset import MODEL_LENGTH_MM
    from .optimize import optimize_design
    from .problem import load_problem
    from .sampler import sample_designs

    if args.k < 1:
        raise GripAlignError(f"--k: must be >= 1, got {args.k}")
    if args.top < 0:
        raise GripAlignError(f"--top: must be >= 0, got {args.top}")
    workers = _workers(args)
    if args.target_mm is not None and not args.target_mm > 0:
        raise GripAlignError(f"--target-mm: must be > 0 (mm), got {args.target_mm}")
    problem = load_problem(args.part)
    res = optimize_design(problem, target_mm=args.target_mm,
                          progress=False if args.no_progress else None)
    sres = None
    if args.method == "both":
        sres = sample_designs(problem, args.k, progress=False if args.no_progress else None,
                              workers=workers)
    if args.output and res.success:
        out = res.design.to_dict() if sres is None else \
            [res.design.to_dict()] + ([sres.best.to_dict()] if sres.best is not None else [])
        _write_json(args.output, out)
    if args.json:
        d = res.to_dict()
        if sres is not None:
            d["sampled_best"] = None if sres.best is None else sres.best.to_dict()
        print(json.dumps(d, indent=1))
        return 0 if res.success else 1
    st = res.stats
    if not res.success:
        print(f"part {problem.name}: no design: {res.message}")
        return 1
    print(f"part {problem.name}: optimised design ({st.time_s:.2f} s: NLP {st.nlp_s:.2f} s over "
          f"{st.starts} starts, {st.nlp_iterations} IPOPT iterations; closure LP "
          f"{st.lp_s:.2f} s; certificate {st.certify_s:.2f} s; certified polish "
          f"{st.polish_s:.2f} s, +{st.polish_gain_mm:.3f} mm; second start {st.seed_s:.2f} s "
          f"beside them, {st.seed_wait_s:.2f} s waited for)")
    _print_design(res.design)
    if st.model_scale > 1:
        print(f"  judged and optimised on the part scaled by {st.model_scale} (below the "
              f"model's {MODEL_LENGTH_MM:g} mm); the lengths here are the part's")
    if st.start != "NLP":
        print(f"  start: the best design of the {st.start.replace('k=', 'at k = ')}, "
              "polished (it beat the NLP's start)")
    if res.limiting:
        # the NLP's rows; the polish may have moved the design off them
        at = "at the NLP's optimum" if st.polish_rounds else ""
        print(f"  limited by{' (' + at + ')' if at else ''}: {', '.join(res.limiting)}")
    if sres is not None:
        if sres.best is None:
            print(f"sampler k = {args.k}: {sres.message}")
        else:
            print(f"sampler k = {args.k}, best of {len(sres.designs)} solutions "
                  f"({sres.stats.time_s:.2f} s):")
            _print_design(sres.best)
            ratio = res.design.certificate.half_width_mm / sres.best.certificate.half_width_mm
            print(f"  optimised / sampled half-width: x{ratio:.2f}")
    if args.output:
        print(f"  wrote {args.output}")
    return 0


def _cmd_compare(args: argparse.Namespace) -> int:
    from .compare import compare
    from .problem import load_problem

    problem = load_problem(args.part)
    cmp_ = compare(problem, args.ks, progress=False if args.no_progress else None)
    if args.output:
        _write_json(args.output, cmp_.to_dict())
    if args.json:
        print(json.dumps(cmp_.to_dict(), indent=1))
    else:
        print(f"part {problem.name}: optimised against sampled (one certificate judges all)")
        print(cmp_.table())
    return 0 if cmp_.rows[0].design is not None else 1


def _cmd_map(args: argparse.Namespace) -> int:
    from .problem import load_problem
    from .tradeoffs import alignability_map

    problem = load_problem(args.part)
    m = alignability_map(problem, n=args.n, progress=False if args.no_progress else None)
    if args.output:
        _write_json(args.output, m.to_dict())
    if args.json:
        print(json.dumps(m.to_dict(), indent=1))
        return 0
    print(f"part {problem.name}: best certified half-width per theta_d "
          f"(theta_C = {m.theta_C_deg:.2f}°, theta_l = {m.theta_l_deg:.2f}°)")
    print("  theta_d   half-width [mm]   limited by")
    for a, w, why in zip(m.theta_d_deg, m.half_width_mm, m.limiting):
        print(f"  {a:6.2f}°   {w:14.3f}   {'(no design) ' if w <= 0 else ''}{why or '-'}")
    return 0


def _cmd_sample(args: argparse.Namespace) -> int:
    from .problem import load_problem
    from .sampler import sample_designs

    if args.k < 1:
        raise GripAlignError(f"--k: must be >= 1, got {args.k}")
    if args.top < 0:
        raise GripAlignError(f"--top: must be >= 0, got {args.top}")
    workers = _workers(args)
    problem = load_problem(args.part)
    res = sample_designs(problem, args.k, rank=not args.no_rank,
                         progress=False if args.no_progress else None, workers=workers)
    if args.output:
        _write_json(args.output, [d.to_dict() for d in res.designs[:]])
    if args.json:
        print(json.dumps(res.to_dict(), indent=1))
    else:
        st = res.stats
        print(f"part {problem.name}: sampler k = {args.k}: {res.message} "
              f"({st.time_s:.2f} s)")
        print("  candidates: " + ", ".join(f"{r} {n}" for r, n in st.candidates.items()))
        print(f"  toppling pairs {st.pairs_feasible}/{st.pairs_tested} feasible; accessible B "
              f"{st.B_accessible}, B' {st.B_prime_accessible} (summed over pairs); "
              f"form-closure checks {st.closure_checks}; solutions {st.solutions}")
        if res.designs and args.top:
            print("  rank  half    window [mm]      margin  closure     d_A    d_A'     d_B"
                  "    d_B'     x_AB   x_A'B'")
            for i, d in enumerate(res.designs[:args.top], 1):
                print("  " + _design_row(i, d))
            best = res.designs[0]
            print(f"  best design (certified {'valid' if best.certificate.valid else 'INVALID'}), "
                  "tips at theta_d (canonical frame, mm):")
            for role, c in best.tips.items():
                print(f"    {role:<8} x = {c.x:8.3f}  z = {c.z:8.3f}  on e{c.edge}, w = {c.w:.3f}")
        if args.output:
            print(f"  wrote {len(res.designs)} designs to {args.output}")
    if res.status == "interrupted":
        return 130
    return 0 if res.success else 1


def _cmd_bench(args: argparse.Namespace) -> int:
    from .bench import main_bench

    match_ks = args.match_k or ()
    if any(k < 1 for k in match_ks):
        raise GripAlignError(f"--match-k: need whole numbers >= 1, got {args.match_k}")
    main_bench(quick=args.quick, match_ks=match_ks)
    return 0


_COMMANDS = {"parts": _cmd_parts, "info": _cmd_info, "check": _cmd_check,
             "design": _cmd_design, "compare": _cmd_compare, "map": _cmd_map,
             "bench": _cmd_bench}

from .cli_viz import COMMANDS as _VIZ_COMMANDS  # noqa: E402  (plot, export)

_COMMANDS.update(_VIZ_COMMANDS)

from .sim.cli import COMMANDS as _SIM_COMMANDS  # noqa: E402  (simulate, sweep)

_COMMANDS.update(_SIM_COMMANDS)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``gripalign``; returns the exit code."""
    args = _parser().parse_args(argv)
    try:
        return _COMMANDS[args.command](args)
    except GripAlignError as exc:
        print(f"gripalign: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("gripalign: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
