"""README.md stays true: its CLI reference is the argparse parser's, its tour figures are
the ones the figure script draws, and its plot/export commands run as written."""

from __future__ import annotations

import re
import shlex
from pathlib import Path

import pytest

from gripalign_opt import _readme
from gripalign_opt.cli import _parser, main

ROOT = Path(__file__).resolve().parent.parent
README = (ROOT / "README.md").read_text(encoding="utf-8")


def test_cli_reference_is_in_sync_with_argparse():
    """If this fails, run: python -m gripalign_opt._readme cli-reference --write README.md"""
    assert _readme.readme_section(README) == _readme.cli_reference()


def test_cli_reference_names_every_subcommand_and_option():
    # independent of the generator: walk the parser and look for each name in the README text
    section = _readme.readme_section(README)
    sub = next(a for a in _parser()._actions if hasattr(a, "choices") and isinstance(a.choices,
                                                                                     dict))
    for name, p in sub.choices.items():
        assert f"`gripalign {name}" in section
        for a in p._actions:
            for opt in a.option_strings:
                if opt not in ("-h", "--help"):
                    assert opt in section, (name, opt)


@pytest.mark.heavy
def test_tour_figures_are_the_scripts(tmp_path):
    shown = set(re.findall(r"\]\((notebooks/figures/[^)]+\.png)\)", README))
    assert shown == {f"{_readme.FIGURE_DIR}/{f}" for f in _readme.FIGURES}
    for f in shown:
        assert (ROOT / f).read_bytes()[:4] == b"\x89PNG"
    paths = _readme.make_figures(tmp_path, dpi=40, grid=12)
    assert sorted(p.name for p in paths) == sorted(_readme.FIGURES)
    assert all(p.read_bytes()[:4] == b"\x89PNG" for p in paths)


def _readme_commands(prefix):
    return [line.split("#")[0].strip() for line in README.splitlines()
            if line.startswith(prefix) and " -o " in line and "KIND" not in line
            and "DESIGN.json" not in line]


@pytest.mark.parametrize("line", _readme_commands("gripalign plot")
                         + _readme_commands("gripalign export"))
def test_readme_plot_commands_run_as_written(line, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    argv = shlex.split(line)[1:]
    assert main(argv) == 0
    out = argv[argv.index("-o") + 1]
    assert (tmp_path / out).stat().st_size > 1000


def test_readme_has_plot_commands():
    assert len(_readme_commands("gripalign plot")) >= 3
