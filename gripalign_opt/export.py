"""Jaw plates for the workshop: each plate with its two tips, dimensioned, in mm (DXF, SVG).

The paper's jaws were hand-built from aluminium stock.  Each jaw here is a rectangular
plate seen from the side (the part's vertical X-Z plane) with two point tips on pins
sticking out of its working face toward the part.  Tip positions are dimensioned from two
reference edges of the plate:

- ``u``: from the working face, toward the part (mm);
- ``v``: from the bottom edge, up (mm).  At the nominal gripper height the bottom edge
  sits ``bottom_mm`` above the table, so a tip's height above the table is
  ``bottom_mm + v``.

The face sits far enough behind the driving tip that the plate never meets the part on
[0, θ_d] (:func:`jaw_faces`), plus ``pin_mm``: the shortest pin.  Coordinates are the
design's canonical frame (for a clockwise task, solved on the mirror image, the "right"
jaw is the user's left jaw; the drawing says so).

DXF goes through ezdxf (imported lazily); SVG is written as plain XML.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .design import Design
from .errors import GripAlignError
from .geometry import chord, rotated_vertices

__all__ = ["TipMark", "JawPlate", "jaw_faces", "jaw_plates", "export_jaws", "write_dxf",
           "write_svg"]

# dimension text and arrows readable at 1:1 in mm (ezdxf's EZDXF style is scaled for m)
_DIM = {"dimlfac": 1.0, "dimtxt": 2.5, "dimasz": 1.8, "dimdec": 2, "dimexe": 1.0, "dimexo": 0.6, "dimgap": 0.6}

_LABEL = {"A": "A", "A_prime": "A'", "B": "B", "B_prime": "B'"}


@dataclass(frozen=True)
class TipMark:
    """One tip on its plate: plate coordinates ``(u, v)`` and design coordinates (mm)."""

    role: str
    label: str
    u: float
    v: float
    x: float
    z: float

    def to_dict(self) -> dict[str, Any]:
        return {"role": self.role, "label": self.label, "u_mm": self.u, "v_mm": self.v,
                "x_mm": self.x, "z_mm": self.z}


@dataclass(frozen=True)
class JawPlate:
    """A jaw plate: its size, where it sits, and its two tips (all mm).

    Attributes
    ----------
    name : str
        ``"right jaw"`` (A, B) or ``"left jaw"`` (A', B'), canonical frame.
    side : str
        ``"right"`` or ``"left"``.
    width, height : float
        Plate thickness (along u) and height (along v).
    bottom_mm : float
        Height of the bottom edge above the table at the nominal gripper height.
    face_x : float
        x of the working face in the final pose (canonical frame).
    tips : tuple of TipMark
    """

    name: str
    side: str
    width: float
    height: float
    bottom_mm: float
    face_x: float
    tips: tuple[TipMark, ...]

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "side": self.side, "width_mm": self.width,
                "height_mm": self.height, "bottom_mm": self.bottom_mm, "face_x_mm": self.face_x,
                "tips": [t.to_dict() for t in self.tips]}


def jaw_faces(problem, design: Design, *, n_theta: int = 121) -> dict[str, float]:
    """How far each jaw's face must sit beyond its driving tip so that the plate never meets
    the part on [0, θ_d] (mm, signed: ``+`` right of A, ``-`` left of A').

    The jaws are rigid, so the face keeps this offset from its driving tip throughout.
    """
    th = np.linspace(0.0, problem.theta_d, int(n_theta))
    V = rotated_vertices(problem, th)
    h = design.heights
    xA = chord(problem, th, np.full(th.size, h["d_A"])).x_right
    xAp = chord(problem, th, np.full(th.size, h["d_A_prime"])).x_left
    o = design.offsets
    right = np.nanmax(np.concatenate([V[:, :, 0].max(axis=1) - xA, [o["x_AB"], 0.0]]))
    left = np.nanmin(np.concatenate([V[:, :, 0].min(axis=1) - xAp,
                                     [o["x_A_prime_B_prime"], 0.0]]))
    return {"right": float(right), "left": float(left)}


def jaw_plates(design: Design, *, pin_mm: float = 5.0, thickness_mm: float = 10.0,
               margin_mm: float = 5.0) -> tuple[JawPlate, JawPlate]:
    """The two plates of a design, tips in plate coordinates (see the module docstring).

    Parameters
    ----------
    design : Design
    pin_mm : float
        Length of the shortest pin (face to tip), mm.
    thickness_mm : float
        Plate thickness along u, mm.
    margin_mm : float
        Plate material above the highest tip and (at most, keeping the plate above the
        table) below the lowest one, mm.
    """
    for name, v in (("pin_mm", pin_mm), ("thickness_mm", thickness_mm), ("margin_mm", margin_mm)):
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise GripAlignError(f"{name}: must be a positive length in mm, got {v!r}")
    p = design.problem
    faces = jaw_faces(p, design)
    mirrored = p.frame.mirrored
    out = []
    for side, roles in (("right", ("A", "B")), ("left", ("A_prime", "B_prime"))):
        c = [design.tips[r] for r in roles]
        sgn = 1.0 if side == "right" else -1.0
        face_x = c[0].x + faces[side] + sgn * pin_mm
        zmin = min(t.z for t in c)
        bottom = zmin - min(margin_mm, 0.5 * zmin)
        top = max(t.z for t in c) + margin_mm
        tips = tuple(TipMark(r, _LABEL[r], sgn * (face_x - t.x), t.z - bottom, t.x, t.z)
                     for r, t in zip(roles, c))
        user_side = ("left" if side == "right" else "right") if mirrored else side
        name = f"{side} jaw ({', '.join(_LABEL[r] for r in roles)})"
        if mirrored:
            name += f", the user's {user_side} jaw (mirrored task)"
        out.append(JawPlate(name, side, float(thickness_mm), float(top - bottom), float(bottom),
                            float(face_x), tips))
    return out[0], out[1]


def _layout(plates: tuple[JawPlate, ...], gap: float = 40.0) -> list[tuple[float, float]]:
    """Drawing position of each plate's reference corner (face x bottom edge)."""
    pos = []
    x = 0.0
    for pl in plates:
        umax = max(t.u for t in pl.tips)
        if pl.side == "right":        # face on the left of the plate, tips to its left
            x += umax
            pos.append((x, 0.0))
            x += pl.width + gap
        else:                          # face on the right, tips to its right
            x += pl.width
            pos.append((x, 0.0))
            x += umax + gap
    return pos


def _tip_xy(pl: JawPlate, t: TipMark, ox: float, oy: float) -> tuple[float, float]:
    return (ox - t.u, oy + t.v) if pl.side == "right" else (ox + t.u, oy + t.v)


def write_dxf(plates: tuple[JawPlate, ...], path: str | Path, *, tip_radius_mm: float = 0.5,
              title: str = "") -> None:
    """Write the plates to a DXF file (units mm) with ezdxf.

    Layers: ``PLATE`` (outline), ``PINS``, ``TIP_A`` / ``TIP_B`` / ``TIP_A_PRIME`` /
    ``TIP_B_PRIME`` (a circle of ``tip_radius_mm`` and a point at each tip), ``DIMS``
    (linear dimensions of u from the face and v from the bottom edge), ``TEXT``.
    """
    try:
        import ezdxf
        from ezdxf import units
    except ImportError:  # pragma: no cover
        raise GripAlignError("export: DXF needs ezdxf (pip install ezdxf, or the 'export' "
                             "extra)") from None
    doc = ezdxf.new("R2010", setup=True)
    doc.units = units.MM
    doc.header["$MEASUREMENT"] = 1  # metric
    for name, color in (("PLATE", 7), ("PINS", 8), ("DIMS", 1), ("TEXT", 7), ("TIP_A", 3),
                        ("TIP_B", 3), ("TIP_A_PRIME", 5), ("TIP_B_PRIME", 5)):
        doc.layers.add(name, color=color)
    msp = doc.modelspace()
    for j, (pl, (ox, oy)) in enumerate(zip(plates, _layout(plates))):
        x0 = ox if pl.side == "right" else ox - pl.width
        msp.add_lwpolyline([(x0, oy), (x0 + pl.width, oy), (x0 + pl.width, oy + pl.height),
                            (x0, oy + pl.height)], close=True, dxfattribs={"layer": "PLATE"})
        for k, t in enumerate(sorted(pl.tips, key=lambda t: t.v)):
            tx, ty = _tip_xy(pl, t, ox, oy)
            layer = "TIP_" + t.role.upper()
            msp.add_line((ox, ty), (tx, ty), dxfattribs={"layer": "PINS"})
            msp.add_circle((tx, ty), tip_radius_mm, dxfattribs={"layer": layer})
            msp.add_point((tx, ty), dxfattribs={"layer": layer})
            msp.add_text(t.label, height=3.0, dxfattribs={"layer": "TEXT"}).set_placement(
                (tx, ty - 4.5))
            # u from the face, drawn above the tip; v from the bottom edge, beside the plate
            msp.add_linear_dim(base=(0.5 * (ox + tx), ty + 6.0), p1=(ox, ty), p2=(tx, ty),
                               angle=0, dimstyle="EZDXF", override=_DIM,
                               dxfattribs={"layer": "DIMS"}).render()
            far = x0 + pl.width if pl.side == "right" else x0
            bx = far + (1 if pl.side == "right" else -1) * (8.0 + 8.0 * k)
            msp.add_linear_dim(base=(bx, oy + 0.5 * t.v), p1=(far, oy), p2=(tx, ty), angle=90,
                               dimstyle="EZDXF", override=_DIM,
                               dxfattribs={"layer": "DIMS"}).render()
        note = (f"{pl.name}: u from the working face, v from the bottom edge, mm; bottom edge "
                f"{pl.bottom_mm:.3f} mm above the table at nominal height")
        msp.add_text(note, height=2.0, dxfattribs={"layer": "TEXT"}).set_placement(
            (0.0, oy - 8.0 - 4.0 * j))
    if title:
        msp.add_text(title, height=3.0, dxfattribs={"layer": "TEXT"}).set_placement(
            (0.0, -10.0 - 4.0 * len(plates)))
    doc.saveas(str(path))


def write_svg(plates: tuple[JawPlate, ...], path: str | Path, *, tip_radius_mm: float = 0.5,
              title: str = "") -> None:
    """Write the plates to an SVG file at 1:1 in mm.

    Each tip is a ``circle`` with ``id="tip-<role>"``; each plate's reference corner
    (working face x bottom edge) a zero-size ``circle`` with ``id="ref-<side>"``; SVG's y
    axis points down, so a tip sits at ``(ref_x -/+ u, ref_y - v)``.
    """
    pos = _layout(plates)
    pad = 30.0
    xs, ys = [], []
    for pl, (ox, oy) in zip(plates, pos):
        x0 = ox if pl.side == "right" else ox - pl.width
        xs += [x0, x0 + pl.width] + [_tip_xy(pl, t, ox, oy)[0] for t in pl.tips]
        ys += [oy, oy + pl.height]
    xmin, xmax = min(xs) - pad, max(xs) + pad
    ymin, ymax = min(ys) - pad, max(ys) + pad
    W, H = xmax - xmin, ymax - ymin

    def X(x: float) -> float:
        return round(x - xmin, 4)

    def Y(y: float) -> float:
        return round(ymax - y, 4)

    svg = ET.Element("svg", xmlns="http://www.w3.org/2000/svg", version="1.1",
                     width=f"{W:.3f}mm", height=f"{H:.3f}mm", viewBox=f"0 0 {W:.4f} {H:.4f}")
    ET.SubElement(svg, "title").text = title or "gripalign jaw plates (mm)"
    style = {"fill": "none", "stroke": "black", "stroke-width": "0.3"}
    dim = {"stroke": "#c00000", "stroke-width": "0.2", "fill": "none"}
    txt = {"font-family": "sans-serif", "fill": "black"}
    for pl, (ox, oy) in zip(plates, pos):
        g = ET.SubElement(svg, "g", id=f"plate-{pl.side}")
        x0 = ox if pl.side == "right" else ox - pl.width
        ET.SubElement(g, "rect", x=str(X(x0)), y=str(Y(oy + pl.height)), width=str(pl.width),
                      height=str(pl.height), **style)
        ET.SubElement(g, "circle", id=f"ref-{pl.side}", cx=str(X(ox)), cy=str(Y(oy)), r="0")
        sgn = -1.0 if pl.side == "right" else 1.0
        for k, t in enumerate(sorted(pl.tips, key=lambda t: t.v)):
            tx, ty = _tip_xy(pl, t, ox, oy)
            ET.SubElement(g, "line", x1=str(X(ox)), y1=str(Y(ty)), x2=str(X(tx)), y2=str(Y(ty)),
                          stroke="gray", **{"stroke-width": "0.6"})
            ET.SubElement(g, "circle", id=f"tip-{t.role}", cx=str(X(tx)), cy=str(Y(ty)),
                          r=str(tip_radius_mm), fill="black")
            ET.SubElement(g, "text", x=str(X(tx)), y=str(Y(ty - 4.0)),
                          **{"font-size": "3", **txt}).text = t.label
            # u dimension above the tip
            yd = ty + 5.0
            ET.SubElement(g, "line", x1=str(X(ox)), y1=str(Y(yd)), x2=str(X(tx)), y2=str(Y(yd)),
                          **dim)
            ET.SubElement(g, "text", x=str(X(0.5 * (ox + tx))), y=str(Y(yd + 0.8)),
                          **{"font-size": "2.2", "text-anchor": "middle", "fill": "#c00000",
                             "font-family": "sans-serif"}).text = f"u = {t.u:.2f}"
            # v dimension beside the plate
            far = x0 + pl.width if pl.side == "right" else x0
            bx = far - sgn * (6.0 + 10.0 * k)
            ET.SubElement(g, "line", x1=str(X(bx)), y1=str(Y(oy)), x2=str(X(bx)), y2=str(Y(ty)),
                          **dim)
            ET.SubElement(g, "line", x1=str(X(far)), y1=str(Y(ty)), x2=str(X(bx)),
                          y2=str(Y(ty)), **dim)
            ET.SubElement(g, "text", x=str(X(bx + 0.8)), y=str(Y(0.5 * (oy + ty))),
                          **{"font-size": "2.2", "fill": "#c00000", "font-family": "sans-serif",
                             "transform": f"rotate(-90 {X(bx + 0.8)} {Y(0.5 * (oy + ty))})"}
                          ).text = f"v = {t.v:.2f}"
        nx = ox - max(t.u for t in pl.tips) if pl.side == "right" else x0
        ET.SubElement(g, "text", x=str(X(nx)),
                      y=str(Y(oy - 8.0)), **{"font-size": "2.4", **txt}).text = (
            f"{pl.name}: u from the working face, v from the bottom edge (mm); bottom edge "
            f"{pl.bottom_mm:.3f} mm above the table")
    ET.ElementTree(svg).write(str(path), encoding="utf-8", xml_declaration=True)


def export_jaws(design: Design, path: str | Path, *, pin_mm: float = 5.0,
                thickness_mm: float = 10.0) -> tuple[JawPlate, JawPlate]:
    """Write the design's two jaw plates to ``path`` (``.dxf`` or ``.svg``); returns them.

    Raises
    ------
    GripAlignError
        For another suffix, or bad plate sizes.
    """
    suffix = Path(path).suffix.lower()
    if suffix not in (".dxf", ".svg"):
        raise GripAlignError(f"-o: output must end in .dxf or .svg, got {str(path)!r}")
    plates = jaw_plates(design, pin_mm=pin_mm, thickness_mm=thickness_mm)
    title = f"gripalign jaws for part {design.problem.name} ({design.method}), mm"
    (write_dxf if suffix == ".dxf" else write_svg)(plates, path, title=title)
    return plates
