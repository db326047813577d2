"""The ``gripalign plot`` and ``gripalign export`` subcommands (registered by cli.py).

Kept apart from cli.py so that the figure and export code (matplotlib, ezdxf) is
imported only when these commands run.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from .errors import GripAlignError

#: Figure kinds of ``gripalign plot`` and what each takes as input.
PLOT_KINDS = {
    "functions": "R, V_i, H_i* over theta (Fig. 6); PART, or DESIGN.json for its d_A'",
    "toppling": "toppling function with the design's d_A line (Fig. 9); needs a design",
    "design": "part, tips and jaws at theta = 0 and theta_d (Fig. 12); needs a design",
    "region": "feasible toppling pairs in the (d_A', d_A) plane; PART or DESIGN.json",
    "pareto": "offset window against closure margin of the optimiser's designs; PART",
    "map": "alignability map: best offset window over theta_d; PART",
    "success": "simulated success rate against height offset (Fig. 16); DESIGN.json ..., "
               "--example NAME, or PART for its optimised and sampled designs (fig11 adds "
               "the paper's)",
    "animate": "GIF of the jaws closing on the part (simulated); DESIGN.json or --example",
}


def add_parsers(sub: argparse._SubParsersAction) -> None:
    """Add ``plot`` and ``export`` to the ``gripalign`` subparsers."""
    p = sub.add_parser("plot", help="draw a figure to a PNG, SVG or PDF file")
    p.add_argument("kind", metavar="KIND", help="one of: " + ", ".join(PLOT_KINDS))
    p.add_argument("input", nargs="*", metavar="PART|DESIGN.json",
                   help="part file or embedded name (default fig11), or a design JSON file "
                        "(success: several)")
    p.add_argument("--example", metavar="NAME", help="use an embedded example design (fig12)")
    p.add_argument("-o", "--output", metavar="FILE", required=True,
                   help="output file; the format comes from the suffix (.png, .svg, .pdf; "
                        "animate: .gif)")
    p.add_argument("--d-a-prime", type=float, metavar="MM", dest="d_a_prime",
                   help="functions: height of A' for the rolling functions (mm)")
    p.add_argument("--k", type=int, metavar="K",
                   help="region: overlay the sampler's points at K per edge; success: K of "
                        "the sampled design (default 10)")
    p.add_argument("--no-rank", action="store_true",
                   help="region: skip the sampler's offset windows (faster, no window colours)")
    p.add_argument("--grid", type=int, default=70, metavar="N",
                   help="region: grid points per axis (default 70)")
    p.add_argument("--n", type=int, metavar="N",
                   help="map: angles theta_d (default 12); pareto: half-width levels (default 6)")
    p.add_argument("--trials", type=int, default=10, metavar="N",
                   help="success: simulated trials per offset (default 10; the paper: 50)")
    p.add_argument("--offsets", type=float, nargs=3, metavar=("LO", "HI", "STEP"),
                   default=(-3.0, 3.0, 0.25), help="success: offset grid, mm (default -3 3 0.25)")
    p.add_argument("--processes", type=int, default=2, metavar="N",
                   help="success: worker processes (default 2)")
    p.add_argument("--offset", type=float, default=0.0, metavar="MM",
                   help="animate: height offset of the gripper (default 0 mm)")
    p.add_argument("--seed", type=int, default=0, metavar="S",
                   help="success, animate: seed of the friction draws (default 0)")

    p = sub.add_parser("export", help="jaw plates with their tips, dimensioned, as DXF or SVG")
    p.add_argument("design", nargs="?", metavar="DESIGN.json", help="design JSON file")
    p.add_argument("--example", metavar="NAME", help="export an embedded example design (fig12)")
    p.add_argument("-o", "--output", metavar="FILE", required=True,
                   help="output file, .dxf or .svg (mm)")
    p.add_argument("--pin", type=float, default=5.0, metavar="MM",
                   help="shortest tip pin beyond the plate face (default 5 mm)")


def _read_input(value: str | None, example: str | None):
    """(problem, design or None) from a part/design argument or --example."""
    from .design import design_from_dict, example_design
    from .problem import load_problem

    if example is not None:
        if value is not None:
            raise GripAlignError("plot: give a part/design file or --example NAME, not both")
        d = example_design(example)
        return d.problem, d
    if value is None:
        return load_problem("fig11"), None
    path = Path(value)
    if path.suffix.lower() == ".json" and path.exists():
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
        except json.JSONDecodeError as exc:
            raise GripAlignError(f"input: {path.name} is not valid JSON: {exc}") from None
        if isinstance(data, dict) and "tips" in data:
            d = design_from_dict(data)
            return d.problem, d
    return load_problem(value), None


def _success_designs(args: argparse.Namespace) -> tuple[object, dict]:
    """(problem, {name: design}) for ``plot success``."""
    from .design import example_design
    from .optimize import optimize_design
    from .problem import load_problem
    from .sampler import sample_designs

    if args.example is not None:
        if args.input:
            raise GripAlignError("plot: give design files or --example NAME, not both")
        d = example_design(args.example)
        return d.problem, {f"{args.example} (paper)": d}
    items = [_read_input(v, None) for v in args.input]
    designs = [d for _, d in items if d is not None]
    if designs:
        if len(designs) != len(items):
            raise GripAlignError("plot success: give design files only, or one PART")
        problem = designs[0].problem
        for d in designs[1:]:
            if d.problem.to_dict() != problem.to_dict():
                raise GripAlignError("plot success: the designs are for different parts")
        return problem, {f"{i + 1}: {d.method}": d for i, d in enumerate(designs)}
    if len(items) > 1:
        raise GripAlignError("plot success: give one PART, or design files")
    problem = items[0][0] if items else load_problem("fig11")
    out = {}
    res = optimize_design(problem)
    if res.success:
        out["optimised"] = res.design
    k = 10 if args.k is None else args.k
    best = sample_designs(problem, k, progress=False).best
    if best is not None:
        out[f"sampled (k = {k})"] = best
    if problem.to_dict() == load_problem("fig11").to_dict():
        out["paper (Fig. 12)"] = example_design("fig12")
    if not out:
        raise GripAlignError(f"plot success: no design for {problem.name}")
    return problem, out


def _plot_success(args: argparse.Namespace, plots, ax):
    import numpy as np

    from .certificate import certify
    from .sim.sweep import sweep

    if args.trials < 1:
        raise GripAlignError(f"--trials: must be >= 1, got {args.trials}")
    lo, hi, step = args.offsets
    if not (step > 0 and hi >= lo):
        raise GripAlignError("--offsets: need LO <= HI and STEP > 0 (mm)")
    offs = np.round(np.arange(lo, hi + step / 2, step), 9)
    problem, designs = _success_designs(args)
    sweeps, windows = {}, {}
    for name, d in designs.items():
        sweeps[name] = sweep(problem, d, offsets=offs, trials=args.trials,
                             processes=args.processes, progress=False, seed=args.seed)
        w = certify(problem, d).offset_window_mm
        if w is not None:
            windows[name] = w
        sim_w = sweeps[name].window_mm
        print(f"  {name}: model window "
              + ("none" if w is None else f"[{w[0]:+.2f}, {w[1]:+.2f}] mm")
              + ", simulated " + ("none" if sim_w is None
                                  else f"[{sim_w[0]:+.2f}, {sim_w[1]:+.2f}] mm"))
    return plots.plot_sweeps(sweeps, model_windows=windows, ax=ax)


def _animate(args: argparse.Namespace) -> int:
    from .sim import simulate
    from .sim.plots import animate_trial

    if Path(args.output).suffix.lower() != ".gif":
        raise GripAlignError(f"-o: animate writes a .gif, got {args.output!r}")
    if len(args.input) > 1:
        raise GripAlignError("plot animate: give one design")
    problem, design = _read_input(args.input[0] if args.input else None, args.example)
    if design is None:
        raise GripAlignError("plot animate: needs a design (DESIGN.json or --example fig12)")
    r = simulate(problem, design, offset_mm=args.offset, seed=args.seed, trajectory=True)
    animate_trial(r, args.output)
    print(f"wrote animation to {args.output} ({r.outcome}, theta = {r.final_theta_deg:.1f} deg)")
    return 0


def cmd_plot(args: argparse.Namespace) -> int:
    if args.kind not in PLOT_KINDS:
        raise GripAlignError(f"plot: unknown kind {args.kind!r} (known: {', '.join(PLOT_KINDS)})")
    if args.kind == "animate":
        import matplotlib

        matplotlib.use("Agg")
        return _animate(args)
    suffix = Path(args.output).suffix.lower()
    if suffix not in (".png", ".svg", ".pdf"):
        raise GripAlignError(f"-o: output must end in .png, .svg or .pdf, got {args.output!r}")
    if args.n is not None and args.n < (2 if args.kind == "pareto" else 1):
        raise GripAlignError(f"--n: too small, got {args.n}")
    if args.k is not None and args.k < 1:
        raise GripAlignError(f"--k: must be >= 1, got {args.k}")
    if args.grid < 2:
        raise GripAlignError(f"--grid: must be >= 2, got {args.grid}")

    import matplotlib

    matplotlib.use("Agg")  # a file is written, never a window: no display needed
    import matplotlib.pyplot as plt

    from . import plots

    if args.kind == "success":
        fig = _plot_success(args, plots, None).figure
        plots.save_figure(fig, args.output)
        plt.close(fig)
        print(f"wrote success figure to {args.output}")
        return 0
    if len(args.input) > 1:
        raise GripAlignError(f"plot {args.kind}: give one part or design")
    problem, design = _read_input(args.input[0] if args.input else None, args.example)
    if args.kind in ("toppling", "design") and design is None:
        raise GripAlignError(f"plot {args.kind}: needs a design (DESIGN.json or --example fig12)")

    if args.kind == "functions":
        dAp = args.d_a_prime
        if dAp is None and design is not None:
            dAp = design.heights["d_A_prime"]
        fig = plots.plot_functions(problem, d_A_prime=dAp).figure
    elif args.kind == "toppling":
        fig = plots.plot_toppling(problem, design).figure
    elif args.kind == "design":
        fig = plots.plot_design_pair(problem, design)
    elif args.kind == "pareto":
        from .optimize import optimize_design
        from .tradeoffs import pareto_front

        res = optimize_design(problem)
        if not res.success:
            raise GripAlignError(f"plot pareto: no design for {problem.name} ({res.message})")
        ax = plots.plot_pareto_front(pareto_front(problem, res, n=args.n or 6))
        ax.set_title(f"{problem.name}: {ax.get_title()}")
        fig = ax.figure
    elif args.kind == "map":
        from .tradeoffs import alignability_map

        amap = alignability_map(problem, n=args.n or 12, progress=False)
        ax = plots.plot_map(amap)
        ax.set_title(f"{problem.name}: alignability map")
        fig = ax.figure
    else:
        sample = None
        if args.k is not None:
            from .sampler import sample_designs

            sample = sample_designs(problem, args.k, rank=not args.no_rank, progress=False)
        fig = plots.plot_feasible_region(problem, sample=sample, optimum=design,
                                         optimum_label="design", n=args.grid).figure
    plots.save_figure(fig, args.output)
    plt.close(fig)
    print(f"wrote {args.kind} figure to {args.output}")
    return 0


def cmd_export(args: argparse.Namespace) -> int:
    from .design import example_design, load_design
    from .export import export_jaws

    if (args.design is None) == (args.example is None):
        raise GripAlignError("export: give a design file or --example NAME (one of them)")
    design = example_design(args.example) if args.example else load_design(args.design)
    plates = export_jaws(design, args.output, pin_mm=args.pin)
    print(f"wrote {len(plates)} jaw plates to {args.output} (mm):")
    for pl in plates:
        for t in pl.tips:
            print(f"  {pl.name:<10} tip {t.label:<3} {t.u:8.3f} mm from the face, "
                  f"{t.v:8.3f} mm above the bottom edge")
    return 0


COMMANDS = {"plot": cmd_plot, "export": cmd_export}
