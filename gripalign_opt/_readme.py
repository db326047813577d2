"""Generated parts of README.md: the tour's figures and the CLI reference.

Regenerate both from a clone (the tests check that README.md is in sync)::

    python -m gripalign_opt._readme figures            # PNGs into notebooks/figures/
    python -m gripalign_opt._readme cli-reference --write README.md
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

START = "<!-- cli-reference:start (generated: python -m gripalign_opt._readme cli-reference --write README.md) -->"
END = "<!-- cli-reference:end -->"

#: The figures of the README tour, as produced by :func:`make_figures`.
FIGURES = ("toppling_fig12.png", "design_fig12.png", "region_fig11.png")
FIGURE_DIR = "notebooks/figures"


def _subparsers(ap: argparse.ArgumentParser) -> argparse._SubParsersAction:
    return next(a for a in ap._actions if isinstance(a, argparse._SubParsersAction))


def _arg_name(a: argparse.Action) -> str:
    if not a.option_strings:
        name = a.metavar or a.dest
        return {"?": f"[{name}]", "*": f"[{name} ...]"}.get(a.nargs, name)
    if a.nargs == 0:
        return ", ".join(a.option_strings)
    mv = a.metavar or (a.dest.upper())
    if isinstance(mv, tuple):  # nargs=3 with a metavar per value, e.g. LO HI STEP
        mv = " ".join(mv)
    if a.choices is not None and a.metavar is None:
        mv = "{" + ",".join(map(str, a.choices)) + "}"
    return ", ".join(f"{o} {mv}" for o in a.option_strings)


def cli_reference() -> str:
    """The CLI reference in Markdown, generated from the ``gripalign`` argparse parser."""
    from .cli import _parser

    ap = _parser()
    sub = _subparsers(ap)
    helps = {a.dest: a.help for a in sub._choices_actions}
    out = [f"{ap.description}", ""]
    for name, p in sub.choices.items():
        acts = [a for a in p._actions if not isinstance(a, argparse._HelpAction)]
        pos = " ".join(_arg_name(a) for a in acts if not a.option_strings)
        req = " ".join(_arg_name(a).split(", ")[0] for a in acts if a.option_strings and a.required)
        head = " ".join(s for s in (f"gripalign {name}", pos, req, "[options]"
                                    if any(a.option_strings and not a.required for a in acts)
                                    else "") if s)
        summary = helps.get(name) or ""
        out += [f"#### `{head}`", "", summary[:1].upper() + summary[1:] + ".", ""]
        if acts:
            out += ["| argument | meaning |", "|---|---|"]
            for a in acts:
                text = (a.help or "").replace("|", "\\|")
                if a.required and a.option_strings:
                    text += " (required)"
                elif (a.option_strings and a.default not in (None, False, argparse.SUPPRESS)
                      and "default" not in text):
                    text += f" (default {a.default})"
                out.append(f"| `{_arg_name(a).replace('|', chr(92) + '|')}` | {text} |")
            out.append("")
    return "\n".join(out).rstrip() + "\n"


def readme_section(text: str) -> str:
    """The text between the CLI-reference markers of a README (without the markers)."""
    if START not in text or END not in text:
        raise ValueError("README has no CLI-reference markers")
    return text.split(START, 1)[1].split(END, 1)[0].strip("\n") + "\n"


def update_readme(path: str | Path) -> bool:
    """Rewrite the CLI-reference section of ``path``; returns whether it changed."""
    p = Path(path)
    text = p.read_text(encoding="utf-8")
    head, rest = text.split(START, 1)
    _, tail = rest.split(END, 1)
    new = f"{head}{START}\n{cli_reference()}{END}{tail}"
    if new != text:
        p.write_text(new, encoding="utf-8")
    return new != text


def make_figures(outdir: str | Path, *, dpi: int = 100, grid: int = 70) -> list[Path]:
    """Draw the README tour's figures (:data:`FIGURES`) into ``outdir``; returns the paths.

    The Fig. 11 part with the paper's Fig. 12 design; the region (``grid`` points per axis)
    with the sampler at k = 5 and the optimised design.
    """
    import matplotlib

    matplotlib.use("Agg")  # a script writing files: never a window
    import matplotlib.pyplot as plt

    from . import plots
    from .design import example_design
    from .optimize import optimize_design
    from .sampler import sample_designs

    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    design = example_design("fig12")
    problem = design.problem
    paths = []

    def save(fig, name):
        path = out / name
        fig.savefig(path, dpi=dpi, bbox_inches="tight")  # keep the legends below the axes
        plt.close(fig)
        paths.append(path)

    save(plots.plot_toppling(problem, design).figure, FIGURES[0])
    save(plots.plot_design_pair(problem, design), FIGURES[1])
    res = sample_designs(problem, 5, progress=False)
    opt = optimize_design(problem)
    save(plots.plot_feasible_region(problem, sample=res, optimum=opt.design,
                                    optimum_label="optimised design", n=grid).figure,
         FIGURES[2])
    return paths


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m gripalign_opt._readme",
                                 description="Regenerate the generated parts of README.md.")
    sub = ap.add_subparsers(dest="what", required=True)
    p = sub.add_parser("figures", help="draw the tour's PNGs")
    p.add_argument("outdir", nargs="?", default=FIGURE_DIR)
    p = sub.add_parser("cli-reference", help="print (or --write into README) the CLI reference")
    p.add_argument("--write", metavar="README", help="rewrite the section in this file")
    args = ap.parse_args(argv)
    if args.what == "figures":
        for path in make_figures(args.outdir):
            print(f"wrote {path}")
    elif args.write:
        changed = update_readme(args.write)
        print(f"{args.write}: CLI reference {'updated' if changed else 'already in sync'}")
    else:
        sys.stdout.write(cli_reference())
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
