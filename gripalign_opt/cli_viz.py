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
}


def add_parsers(sub: argparse._SubParsersAction) -> None:
    """Add ``plot`` and ``export`` to the ``gripalign`` subparsers."""
    p = sub.add_parser("plot", help="draw a figure to a PNG, SVG or PDF file")
    p.add_argument("kind", metavar="KIND", help="one of: " + ", ".join(PLOT_KINDS))
    p.add_argument("input", nargs="?", metavar="PART|DESIGN.json",
                   help="part file or embedded name (default fig11), or a design JSON file")
    p.add_argument("--example", metavar="NAME", help="use an embedded example design (fig12)")
    p.add_argument("-o", "--output", metavar="FILE", required=True,
                   help="output file; the format comes from the suffix (.png, .svg, .pdf)")
    p.add_argument("--d-a-prime", type=float, metavar="MM", dest="d_a_prime",
                   help="functions: height of A' for the rolling functions (mm)")
    p.add_argument("--k", type=int, metavar="K",
                   help="region: overlay the sampler's points at K per edge")
    p.add_argument("--no-rank", action="store_true",
                   help="region: skip the sampler's offset windows (faster, no window colours)")
    p.add_argument("--grid", type=int, default=70, metavar="N",
                   help="region: grid points per axis (default 70)")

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


def cmd_plot(args: argparse.Namespace) -> int:
    if args.kind not in PLOT_KINDS:
        raise GripAlignError(f"plot: unknown kind {args.kind!r} (known: {', '.join(PLOT_KINDS)})")
    suffix = Path(args.output).suffix.lower()
    if suffix not in (".png", ".svg", ".pdf"):
        raise GripAlignError(f"-o: output must end in .png, .svg or .pdf, got {args.output!r}")
    problem, design = _read_input(args.input, args.example)
    if args.kind in ("toppling", "design") and design is None:
        raise GripAlignError(f"plot {args.kind}: needs a design (DESIGN.json or --example fig12)")
    if args.k is not None and args.k < 1:
        raise GripAlignError(f"--k: must be >= 1, got {args.k}")
    if args.grid < 2:
        raise GripAlignError(f"--grid: must be >= 2, got {args.grid}")

    import matplotlib

    matplotlib.use("Agg")  # a file is written, never a window: no display needed
    import matplotlib.pyplot as plt

    from . import plots

    if args.kind == "functions":
        dAp = args.d_a_prime
        if dAp is None and design is not None:
            dAp = design.heights["d_A_prime"]
        fig = plots.plot_functions(problem, d_A_prime=dAp).figure
    elif args.kind == "toppling":
        fig = plots.plot_toppling(problem, design).figure
    elif args.kind == "design":
        fig = plots.plot_design_pair(problem, design)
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
