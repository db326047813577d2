"""Tests of gripalign_opt.export and ``gripalign export``: the DXF (read back with ezdxf)
and the SVG (parsed as XML) hold the tips where the design puts them.

The expected tip heights and jaw offsets are computed here from the paper's printed
Fig. 12 points, projected onto the Fig. 11 part turned by 25 degrees (brute force), not
taken from the package."""

from __future__ import annotations

import math
import re
import xml.etree.ElementTree as ET

import ezdxf  # a dev dependency: without it these tests fail, they never skip
import numpy as np
import pytest

from gripalign_opt import GripAlignError, example_design
from gripalign_opt.cli import main
from gripalign_opt.export import export_jaws, jaw_plates


FIG11_V = np.array([[0.0, 0.0], [51.2, 0.0], [64.1, 57.2], [37.5, 96.2], [-32.2, 44.6]])
FIG12_PRINTED = {"A": (5.93, 95.61), "A_prime": (-6.17, 4.55), "B": (42.05, 31.83),
                 "B_prime": (-21.53, 78.02)}


def _expected():
    """Tip points: the printed points projected onto the nearest edge at theta_d = 25 deg."""
    c, s = math.cos(math.radians(25)), math.sin(math.radians(25))
    V = FIG11_V @ np.array([[c, s], [-s, c]])
    out = {}
    for role, p in FIG12_PRINTED.items():
        best = None
        for i in range(5):
            a, b = V[i], V[(i + 1) % 5]
            t = np.clip((np.array(p) - a) @ (b - a) / ((b - a) @ (b - a)), 0, 1)
            q = a + t * (b - a)
            d = np.hypot(*(q - p))
            if best is None or d < best[0]:
                best = (d, q)
        out[role] = best[1]
    return out, V


@pytest.fixture(scope="module")
def design():
    return example_design("fig12")


def _check_plates(found, bottoms, pin):
    """found: role -> (u, v) read from the file; bottoms: side -> bottom edge height."""
    tips, V = _expected()
    # heights above the table: bottom edge + v
    for role, side in (("A", "right"), ("B", "right"), ("A_prime", "left"),
                       ("B_prime", "left")):
        assert abs(bottoms[side] + found[role][1] - tips[role][1]) < 1e-3, role
    # horizontal: the jaw offsets x_AB and x_A'B' between the two tips of a plate
    x_AB = tips["B"][0] - tips["A"][0]
    x_ApBp = tips["B_prime"][0] - tips["A_prime"][0]
    assert abs((found["A"][0] - found["B"][0]) - x_AB) < 1e-3       # right: u = face - x
    assert abs((found["B_prime"][0] - found["A_prime"][0]) - x_ApBp) < 1e-3  # left: x - face
    # every pin at least `pin` long; plate faces clear of the part at theta_d
    assert min(u for u, _ in found.values()) >= pin - 1e-3
    face_r = tips["A"][0] + found["A"][0]
    face_l = tips["A_prime"][0] - found["A_prime"][0]
    assert face_r > V[:, 0].max() and face_l < V[:, 0].min()


def test_dxf_reads_back_with_the_tip_positions(design, tmp_path):
    out = tmp_path / "jaws.dxf"
    export_jaws(design, out, pin_mm=5.0)
    doc = ezdxf.readfile(str(out))
    assert doc.header["$INSUNITS"] == 4  # millimetres
    msp = doc.modelspace()
    plates = [e for e in msp.query("LWPOLYLINE") if e.dxf.layer == "PLATE"]
    assert len(plates) == 2
    boxes = [np.array(list(p.vertices())) for p in plates]
    notes = [t.dxf.text for t in msp.query("TEXT") if "bottom edge" in t.dxf.text]
    bottoms = {}
    for n in notes:
        side = "right" if n.startswith("right") else "left"
        bottoms[side] = float(re.search(r"bottom edge ([0-9.]+) mm", n).group(1))
    found = {}
    dims = sorted(round(d.get_measurement(), 6) for d in msp.query("DIMENSION"))
    for role in ("A", "B", "A_prime", "B_prime"):
        circ = [e for e in msp.query("CIRCLE") if e.dxf.layer == "TIP_" + role.upper()]
        assert len(circ) == 1
        x, y = circ[0].dxf.center.x, circ[0].dxf.center.y
        # the plate that this tip belongs to: the nearest box in x; its face is the nearer side
        box = min(boxes, key=lambda b: min(abs(b[:, 0] - x)))
        xs = np.unique(box[:, 0])
        face = xs[np.argmin(abs(xs - x))]
        found[role] = (abs(face - x), y - box[:, 1].min())
        # the dimensions give u and v too
        for val in found[role]:
            assert min(abs(np.array(dims) - val)) < 1e-6
    assert len(dims) == 8
    _check_plates(found, bottoms, 5.0)


def test_svg_parses_with_the_tip_positions(design, tmp_path):
    out = tmp_path / "jaws.svg"
    plates = export_jaws(design, out, pin_mm=8.0)
    root = ET.parse(out).getroot()
    ns = {"s": "http://www.w3.org/2000/svg"}
    assert root.get("width").endswith("mm")
    circles = {c.get("id"): (float(c.get("cx")), float(c.get("cy")))
               for c in root.iter("{http://www.w3.org/2000/svg}circle")}
    found = {}
    for role, side in (("A", "right"), ("B", "right"), ("A_prime", "left"),
                       ("B_prime", "left")):
        rx, ry = circles[f"ref-{side}"]
        cx, cy = circles[f"tip-{role}"]
        found[role] = (abs(cx - rx), ry - cy)  # SVG y points down
    texts = [t.text for t in root.iterfind(".//s:text", ns) if t.text and "bottom edge" in t.text]
    bottoms = {("right" if t.startswith("right") else "left"):
               float(re.search(r"bottom edge ([0-9.]+) mm", t).group(1)) for t in texts}
    _check_plates(found, bottoms, 8.0)
    assert {p.side for p in plates} == {"right", "left"}


def test_plates_to_dict_and_bad_input(design, tmp_path):
    r, l = jaw_plates(design)
    d = r.to_dict()
    assert d["side"] == "right" and {t["role"] for t in d["tips"]} == {"A", "B"}
    with pytest.raises(GripAlignError, match="pin_mm"):
        jaw_plates(design, pin_mm=-1.0)
    with pytest.raises(GripAlignError, match=".dxf or .svg"):
        export_jaws(design, tmp_path / "jaws.step")


def test_cli_export(tmp_path, capsys):
    out = tmp_path / "j.dxf"
    assert main(["export", "--example", "fig12", "-o", str(out)]) == 0
    assert out.exists() and "tip A'" in capsys.readouterr().out
    # a design file written by `check -o` exports too
    dj = tmp_path / "d.json"
    assert main(["check", "--example", "fig12", "--no-window", "-o", str(dj)]) == 0
    assert main(["export", str(dj), "-o", str(tmp_path / "j.svg")]) == 0
    capsys.readouterr()
    assert main(["export", "-o", str(out)]) == 2
    assert capsys.readouterr().err.count("\n") == 1
