"""Tests of the ``gripalign`` command line tool (gripalign_opt.cli).

Most tests call ``cli.main(argv)`` in-process; one runs the installed console script.
Expected numbers are computed here from the paper's Fig. 11 data, not taken from the tool.
Exit codes (cli.py): 0 success / valid, 1 invalid design, 2 bad input (one stderr line).
"""

from __future__ import annotations

import json
import math
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from gripalign_opt import embedded_parts, load_design
from gripalign_opt import cli
from gripalign_opt.cli import main
from gripalign_opt.design import Design, example_design

# The paper's Fig. 11 part (Sec. VIII), canonical frame, and its COM.
FIG11_V = [[0.0, 0.0], [51.2, 0.0], [64.1, 57.2], [37.5, 96.2], [-32.2, 44.6]]
FIG11_COM = [21.9, 42.3]
THETA_C_DEG = 90.0 - math.degrees(math.atan2(42.3, 21.9))      # COM above P
THETA_L_DEG = 180.0 - math.degrees(math.atan2(44.6, -32.2))    # e_n reaches the table

# The Fig. 12 tip points as printed in the paper (theta_d frame, mm).
FIG12_PRINTED = {"A": (5.93, 95.61), "A_prime": (-6.17, 4.55), "B": (42.05, 31.83),
                 "B_prime": (-21.53, 78.02)}


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def assert_bad_input(code, out, err):
    assert code == 2, (code, out, err)
    lines = err.splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("gripalign: "), err
    assert "Traceback" not in err


def write_design(path: Path, tips, problem="fig11") -> Path:
    data = {"tips": {r: {"x": float(x), "z": float(z)} for r, (x, z) in tips.items()},
            "problem": problem}
    path.write_text(json.dumps(data), encoding="utf-8")
    return path


def fig11_toml(extra: str = "") -> str:
    return (f'name = "fig11"\nvertices = {FIG11_V}\ncom = {FIG11_COM}\nresting_edge = 1\n'
            f'theta_d_deg = 25.0\n{extra}')


# --------------------------------------------------------------------- parts
def test_parts_lists_every_embedded_part(capsys):
    code, out, err = run(capsys, "parts")
    assert code == 0 and err == ""
    listed = [line.split()[0] for line in out.splitlines()[1:] if line.strip()]
    assert sorted(listed) == sorted(embedded_parts())
    assert "fig11" in listed


def test_parts_json(capsys):
    code, out, _ = run(capsys, "parts", "--json")
    assert code == 0
    rows = json.loads(out)
    assert sorted(r["name"] for r in rows) == sorted(embedded_parts())
    fig11 = next(r for r in rows if r["name"] == "fig11")
    assert fig11["n"] == 5
    assert fig11["theta_d_deg"] == pytest.approx(25.0)


# --------------------------------------------------------------------- info
def test_expected_critical_angles_are_the_paper_ones():
    assert THETA_C_DEG == pytest.approx(27.37, abs=0.005)
    assert THETA_L_DEG == pytest.approx(54.17, abs=0.005)


def test_info_default_part_is_fig11(capsys):
    code, out, err = run(capsys, "info")
    assert code == 0 and err == ""
    assert "fig11" in out
    assert re.search(rf"theta_C = {THETA_C_DEG:.2f}°", out), out
    assert re.search(rf"theta_l = {THETA_L_DEG:.2f}°", out), out
    assert "27.37" in out and "54.17" in out


def test_info_json(capsys):
    code, out, _ = run(capsys, "info", "--json")
    assert code == 0
    d = json.loads(out)
    assert d["name"] == "fig11"
    assert d["theta_C_deg"] == pytest.approx(THETA_C_DEG, abs=1e-6)
    assert d["theta_l_deg"] == pytest.approx(THETA_L_DEG, abs=1e-6)
    assert d["theta_d_deg"] == pytest.approx(25.0, abs=1e-9)
    assert [e["edge"] for e in d["edges"]] == [1, 2, 3, 4, 5]
    for k, e in enumerate(d["edges"]):
        a, b = FIG11_V[k], FIG11_V[(k + 1) % 5]
        assert e["length_mm"] == pytest.approx(math.dist(a, b), abs=1e-9)


def test_info_part_file(capsys, tmp_path):
    f = tmp_path / "part.toml"
    f.write_text(fig11_toml(), encoding="utf-8")
    code, out, _ = run(capsys, "info", str(f), "--json")
    assert code == 0
    assert json.loads(out)["theta_C_deg"] == pytest.approx(THETA_C_DEG, abs=1e-6)


def test_info_lever(capsys):
    code, out, err = run(capsys, "info", "lever")
    assert code == 0 and err == ""
    assert "lever" in out and "theta_C" in out
    code, out, _ = run(capsys, "info", "lever", "--json")
    assert code == 0
    assert json.loads(out)["name"] == "lever"


# --------------------------------------------------------------------- check
def test_check_example_fig12(capsys):
    code, out, err = run(capsys, "check", "--example", "fig12")
    assert code == 0, out + err
    assert "VALID" in out and "INVALID" not in out
    assert re.search(r"tightest condition: toppling \(16\) at theta = 0\.00°", out), out
    assert re.search(r"offset window = \[-?\d+\.\d+, -?\d+\.\d+\] mm", out), out


def test_check_example_fig12_json(capsys):
    code, out, _ = run(capsys, "check", "--example", "fig12", "--json", "--no-window")
    assert code == 0
    cert = json.loads(out)
    assert cert["valid"] is True
    assert cert["tightest"] == "toppling (16)"
    assert cert["failed"] == []


def test_check_example_output_file_round_trip(capsys, tmp_path):
    f = tmp_path / "fig12_checked.json"
    code, _, _ = run(capsys, "check", "--example", "fig12", "--no-window", "-o", str(f))
    assert code == 0
    data = json.loads(f.read_text(encoding="utf-8"))
    assert data["certificate"]["valid"] is True
    code, out, err = run(capsys, "check", str(f), "--no-window")
    assert code == 0, out + err
    assert "VALID" in out
    d = load_design(f)
    ref = example_design("fig12")
    for r in ref.tips:
        assert (d.tips[r].x, d.tips[r].z) == pytest.approx((ref.tips[r].x, ref.tips[r].z),
                                                           abs=1e-9)


def test_check_design_file_from_printed_points(capsys, tmp_path):
    f = write_design(tmp_path / "d.json", FIG12_PRINTED)
    code, out, _ = run(capsys, "check", str(f), "--no-window")
    assert code == 0
    assert "VALID" in out
    assert re.search(r"snapped B by 2\.0\d\d mm onto e2", out), out


def _fig12_with(**heights):
    """Fig. 12 with some tips moved to new heights on the same jaw side."""
    ref = example_design("fig12")
    h = dict(ref.heights)
    h.update(heights)
    d = Design.from_heights(ref.problem, **h)
    return {r: (c.x, c.z) for r, c in d.tips.items()}, d


def test_check_invalid_design_A_low_on_e2(capsys, tmp_path):
    # A moved down onto e2 (z = 30 mm): the rolling condition (15) fails.
    tips, d = _fig12_with(d_A=30.0)
    assert d.tips["A"].edge == 2
    f = write_design(tmp_path / "low_A.json", tips)
    code, out, err = run(capsys, "check", str(f), "--no-window")
    assert code == 1, out + err
    assert "INVALID" in out
    assert re.search(r"first failure: toppling \(15\)", out), out
    assert re.search(r"\[FAIL\] toppling \(15\)", out), out


def test_check_invalid_design_B_collides_early(capsys, tmp_path):
    # B moved down onto e1 (z = 5 mm): the part runs into it before theta_d.
    tips, d = _fig12_with(d_B=5.0)
    assert d.tips["B"].edge == 1
    f = write_design(tmp_path / "low_B.json", tips)
    code, out, _ = run(capsys, "check", str(f), "--no-window")
    assert code == 1
    assert "INVALID" in out
    assert re.search(r"first failure: accessibility B\b", out), out
    code, out, _ = run(capsys, "check", str(f), "--no-window", "--json")
    assert code == 1
    cert = json.loads(out)
    assert cert["valid"] is False
    assert "accessibility B" in cert["failed"]


# --------------------------------------------------------------------- bad input
def test_bad_bench_match_k(capsys):
    assert_bad_input(*run(capsys, "bench", "--match-k", "80", "0"))


def test_bad_unknown_part(capsys):
    code, out, err = run(capsys, "info", "no_such_part")
    assert_bad_input(code, out, err)
    assert "no_such_part" in err


def test_bad_missing_part_file(capsys, tmp_path):
    assert_bad_input(*run(capsys, "info", str(tmp_path / "missing.toml")))


def test_bad_part_file_unknown_field(capsys, tmp_path):
    f = tmp_path / "part.toml"
    f.write_text(fig11_toml('colour = "red"\n'), encoding="utf-8")
    code, out, err = run(capsys, "info", str(f))
    assert_bad_input(code, out, err)
    assert "colour" in err


def test_bad_missing_design_file(capsys, tmp_path):
    code, out, err = run(capsys, "check", str(tmp_path / "missing.json"), "--no-window")
    assert_bad_input(code, out, err)
    assert "design file" in err


def test_bad_design_file_invalid_json(capsys, tmp_path):
    f = tmp_path / "broken.json"
    f.write_text('{"tips": {"A": {"x": 1,', encoding="utf-8")
    code, out, err = run(capsys, "check", str(f), "--no-window")
    assert_bad_input(code, out, err)
    assert "JSON" in err


def test_bad_design_file_missing_role(capsys, tmp_path):
    tips = dict(FIG12_PRINTED)
    del tips["B_prime"]
    f = write_design(tmp_path / "d.json", tips)
    code, out, err = run(capsys, "check", str(f), "--no-window")
    assert_bad_input(code, out, err)
    assert "tips.B_prime" in err


def test_bad_check_neither_file_nor_example(capsys):
    assert_bad_input(*run(capsys, "check"))


def test_bad_check_both_file_and_example(capsys, tmp_path):
    f = write_design(tmp_path / "d.json", FIG12_PRINTED)
    assert_bad_input(*run(capsys, "check", str(f), "--example", "fig12"))


def test_bad_unknown_example(capsys):
    code, out, err = run(capsys, "check", "--example", "no_such_design")
    assert_bad_input(code, out, err)
    assert "no_such_design" in err


# --------------------------------------------------------------------- the console script
def _console_command():
    exe = shutil.which("gripalign") or shutil.which("gripalign", path=str(Path(sys.executable).parent))
    return [exe] if exe else [sys.executable, "-m", "gripalign_opt.cli"]


def test_console_script(tmp_path):
    cmd = _console_command()
    r = subprocess.run(cmd + ["check", "--example", "fig12", "--no-window"],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert "VALID" in r.stdout and "toppling (16)" in r.stdout
    r = subprocess.run(cmd + ["info", "no_such_part"], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2
    assert len(r.stderr.splitlines()) == 1 and r.stderr.startswith("gripalign: ")
    assert r.stdout == ""


# ---------------------------------------------------------------- design (sampler)
def test_design_sample_table_json_and_output(tmp_path, capsys):
    out = tmp_path / "sols.json"
    code = cli.main(["design", "--method", "sample", "--k", "3", "--no-progress", "-o", str(out)])
    text = capsys.readouterr().out
    assert code == 0
    assert "solutions" in text and "best design (certified valid)" in text
    data = json.loads(out.read_text())
    assert isinstance(data, list) and data
    assert all(d["certificate"]["valid"] for d in data)
    # each written design is a self-contained design file that check accepts
    one = tmp_path / "one.json"
    one.write_text(json.dumps(data[0]))
    assert cli.main(["check", str(one), "--no-window"]) == 0
    capsys.readouterr()
    assert cli.main(["design", "--method", "sample", "--k", "3", "--json", "--no-progress",
                     "--no-rank"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert res["success"] and res["stats"]["solutions"] == len(res["designs"])


def test_design_no_solution_exits_1(tmp_path, capsys):
    part = tmp_path / "late.toml"
    part.write_text(
        'vertices = [[0, 0], [51.2, 0], [64.1, 57.2], [37.5, 96.2], [-32.2, 44.6]]\n'
        'com = [21.9, 42.3]\ntheta_d_deg = 30.0\n')
    assert cli.main(["design", str(part), "--method", "sample", "--k", "2", "--no-progress",
                     "--no-rank"]) == 1
    assert "no solution" in capsys.readouterr().out
    assert cli.main(["design", str(part)]) == 1
    assert "no design: theta_d is not below theta_C" in capsys.readouterr().out


# ---------------------------------------------------------------- design (optimiser)
def test_design_optimize_table_output_and_json(tmp_path, capsys, reuse_optimize):
    out = tmp_path / "opt.json"
    assert cli.main(["design", "-o", str(out)]) == 0
    text = capsys.readouterr().out
    assert "optimised design" in text and "certified VALID" in text and "offset window" in text
    for role in ("A", "A_prime", "B", "B_prime"):
        assert role in text
    # the written design is a design file that check accepts, with the same window
    data = json.loads(out.read_text())
    assert data["method"] == "optimize" and data["certificate"]["valid"]
    assert cli.main(["check", str(out)]) == 0
    chk = capsys.readouterr().out
    lo, hi = data["certificate"]["offset_window_mm"]
    assert f"[{lo:.2f}, {hi:.2f}]" in chk
    assert cli.main(["design", "--json"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert res["success"] and res["design"]["certificate"]["valid"]
    # a target the NLP's design already reaches: that design, certified in full
    assert cli.main(["design", "--target-mm", "0.3", "--json"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert res["success"] and res["design"]["certificate"]["valid"]
    assert res["design"]["certificate"]["half_width_mm"] >= 0.3


def test_design_of_a_small_part_says_it_was_scaled(tmp_path, capsys):
    """lever (char_length 14.5 mm) is judged and optimised on its copy scaled by 3: the
    table says so, and the design file it writes is of lever itself (check agrees)."""
    out = tmp_path / "lever.json"
    assert cli.main(["design", "lever", "--no-progress", "-o", str(out)]) == 0
    text = capsys.readouterr().out
    assert "on the part scaled by 3" in text and "certified VALID" in text
    data = json.loads(out.read_text())
    assert max(data["heights"].values()) < 25.0   # lever's tips, not the copy's (3x)
    assert cli.main(["check", str(out)]) == 0
    assert "VALID" in capsys.readouterr().out


def test_design_both_compare_and_map(capsys, reuse_optimize):
    assert cli.main(["design", "--method", "both", "--k", "3", "--no-progress"]) == 0
    text = capsys.readouterr().out
    assert "optimised design" in text and "sampler k = 3" in text and "half-width: x" in text
    assert cli.main(["compare", "--ks", "3", "--json", "--no-progress"]) == 0
    rows = json.loads(capsys.readouterr().out)["rows"]
    assert [r["method"] for r in rows] == ["optimise", "sample"] and rows[1]["k"] == 3
    assert cli.main(["map", "--n", "2", "--json", "--no-progress"]) == 0
    m = json.loads(capsys.readouterr().out)
    assert len(m["theta_d_deg"]) == 2 and m["half_width_mm"][0] > 0
    # the second angle (2/3 of theta_l) is past theta_C: no design, and it says why
    assert m["half_width_mm"][1] == 0 and "theta_C" in m["limiting"][1]


@pytest.mark.parametrize("argv", [["design", "--k", "0"], ["design", "nope"],
                                  ["design", "--top", "-1"], ["design", "--target-mm", "0"],
                                  ["design", "--method", "sample", "--workers", "0"]])
def test_design_bad_input_exits_2(argv, capsys):
    assert cli.main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("gripalign: ")


def test_readme_test_command_is_what_ci_runs():
    root = Path(__file__).resolve().parents[1]
    readme = (root / "README.md").read_text().splitlines()
    block = readme[readme.index("```bash") + 1: readme.index("```bash") + 3]
    ci = [ln for ln in (root / ".ci" / "run").read_text().splitlines()
          if ln.startswith("python3 -m venv")]
    assert ci == [block[1]]
    assert "gripalign design" in block[0]
