"""Foot measurements from a mesh: length, ball and heel width, ball girth, instep and arch height.

``python -m reconstruct.measure mesh=PATH [out=DIR] [side=right|left|auto]`` prints the
measurements, writes ``DIR/measurements.json`` and draws the landmarks on
``DIR/landmarks.png`` (default ``DIR``: ``measure/`` beside the mesh).

The mesh is in metres in the world frame (floor Z = 0, sole on it) and is first cut at
``cut`` (10 cm) so the leg is ignored. The foot's long axis is the principal axis of the
sole's footprint (exact area moments of the down-facing triangles near the floor, projected
on the floor); it points from the heel to the toes (the leg stands over the heel). Positions
along the foot are fractions of the length from the back of the heel. The definitions are
those shoes are fitted by (docs/conventions.md, "Foot measurements"):

* length: ISO 7250-1 foot length: the back of the heel (pternion) to the tip of the longest
  toe, parallel to the foot's long axis;
* ball width: ISO 7250-1 foot breadth: the greatest width across the axis in the band
  60-75 %; its medial and lateral extremes are the ball points (first and fifth metatarsal heads);
* heel width: the greatest width across the axis of the band 10-20 % (heel breadth, as lasts use);
* ball girth: the ball (joint) girth of the footwear sizing standards (ISO/TS 19408): the
  tape's loop round the foot over both ball points, in the vertical plane through them (the
  perimeter of the section's convex hull: a tape bridges dents and holes);
* instep height: top of the foot at 50 % (the median of the tops of 5 sections over 45-55 %);
* arch height: underside of the medial arch at 40 %, a quarter of the width in from the
  medial edge, above the floor;
* arch length: the back of the heel to the medial ball point (first metatarsal head), along
  the axis (the heel-to-ball length a Brannock device calls arch length);
* arch index: Cavanagh & Rodgers' (1987): the footprint without the toes in thirds along the
  axis, the middle third's share of its area (:mod:`reconstruct.footprint`; the footprint is
  the surface within ``footprint_height``, 3 mm, of the lowest point). Dimensionless.

What a reconstruction gets wrong is kept out: the leg above ``cut``; the lowest ``skirt`` (6 mm),
where a closed sole flares, sets no extreme of the length, widths or girth; holes are
bridged (girth) or skipped (instep); a lump narrower than the instep window is outvoted.
The shoe size (ISO 9407 Mondopoint: the foot length in mm, to 5 mm) is pipeline.photos'.

All outputs are millimetres. ``measure`` is pure; the CLI is a thin wrapper.
"""
from __future__ import annotations

import sys
from dataclasses import asdict, dataclass
from typing import Optional
from pathlib import Path

import numpy as np

from foot.config import from_cli
from foot.errors import cli_errors
from foot.io.atomic import write_json_atomic
from foot.io.mesh_io import load_mesh
from foot.geometry.mesh import check_mesh, cut_below, face_cross

from .foot_sections import FootFrame, above_skirt, band_extremes, band_width, instep_top, section_girth, underside_at
from .footprint import arch_index
from .measure_png import draw_landmarks


@dataclass(frozen=True)
class MeasureSettings:
    """Where each measurement is taken (metres, or fractions of the foot length)."""

    cut: float = 0.10
    """Keep Z <= cut (metres): the leg above is ignored."""
    sole_height: float = 0.015
    """Down-facing triangles within this height of the lowest point form the footprint."""
    leg_height: float = 0.06
    """Surface above this height (metres) is the ankle/leg, which stands over the heel."""
    ball_band: tuple[float, float] = (0.60, 0.75)
    heel_band: tuple[float, float] = (0.10, 0.20)
    instep_at: float = 0.50
    arch_at: float = 0.40
    arch_inset: float = 0.25
    """Arch probe: this fraction of the local width in from the medial edge."""
    max_floor_gap: float = 0.02
    """The lowest point must be within this height of the floor (metres), else an error."""
    footprint_height: float = 0.003
    """Arch index: the footprint is the down-facing surface within this height (metres) of the
    lowest point (the contact an ink print of the standing foot records)."""
    skirt: float = 0.006
    """Surface within this height (metres) of the lowest point sets no extreme of the length, the
    widths or the girth: a reconstruction's closed sole flares out there (a skirt), while a
    foot's heel, toe and widest points lie higher (FIND feet: above 10 mm)."""
    instep_window: float = 0.05
    """Instep: the median of the tops of 5 sections over ``instep_at`` +- this (fractions of the
    length), so that a lump narrower than the window does not raise it."""


@dataclass(frozen=True)
class Measurements:
    """Foot measurements (mm) with the landmarks they come from (world frame, metres)."""

    length_mm: float
    ball_width_mm: float
    heel_width_mm: float
    ball_girth_mm: float
    instep_height_mm: float
    arch_height_mm: float
    side: str
    """'right' or 'left' (medial side = big-toe side)."""
    side_source: str
    """'given' or 'auto' (from the longest toe's side of the ball)."""
    axis: tuple
    """(3,) unit long axis, heel to toes, horizontal."""
    landmarks: dict
    """name -> (x, y, z) metres: heel, toe, ball_medial, ball_lateral, heel_medial,
    heel_lateral, instep, arch."""
    settings: MeasureSettings
    arch_length_mm: float = 0.0
    """Heel to the medial ball point along the axis (mm)."""
    arch_index: Optional[float] = None
    """Cavanagh-Rodgers arch index (dimensionless; None without a footprint)."""

    def to_dict(self) -> dict:
        return asdict(self)


def measure(verts, faces, side: str = "auto",
            settings: MeasureSettings = MeasureSettings()) -> Measurements:
    """Measure a foot mesh ``verts (V, 3)`` metres, world frame, ``faces (F, 3)``."""
    if side not in ("auto", "right", "left"):
        raise ValueError(f"side must be 'right', 'left' or 'auto', got {side!r}")
    v, f = check_mesh(verts, faces, name="measure mesh")
    if v[:, 2].min() > settings.max_floor_gap or v[:, 2].min() < -settings.max_floor_gap:
        raise ValueError(f"measure: the mesh's lowest point is at Z = {v[:, 2].min():.4f} m; "
                         "expected the sole on the floor Z = 0 (metres, world frame)")
    v, f = cut_below(v, f, settings.cut)
    frame = foot_frame(v, f, settings)
    ball = band_extremes(v, f, frame, settings.ball_band, settings.skirt)
    heel = band_extremes(v, f, frame, settings.heel_band, settings.skirt)
    side, source = _side(v, frame, ball, side)
    medial = 1.0 if side == "right" else -1.0
    m_ball = ball["max"] if medial > 0 else ball["min"]
    l_ball = ball["min"] if medial > 0 else ball["max"]
    girth = section_girth(v, f, frame, m_ball, l_ball, settings.skirt)
    instep = instep_top(v, f, frame, settings.instep_at, settings.instep_window)
    arch = underside_at(v, f, frame, settings.arch_at, settings.arch_inset, medial)
    above = above_skirt(v, f, settings.skirt)
    u, _ = frame.uw(above)
    lm = {"heel": above[np.argmin(u)], "toe": above[np.argmax(u)],
          "ball_medial": m_ball, "ball_lateral": l_ball,
          "heel_medial": heel["max"] if medial > 0 else heel["min"],
          "heel_lateral": heel["min"] if medial > 0 else heel["max"],
          "instep": instep, "arch": arch}
    return Measurements(
        length_mm=1000.0 * frame.length, ball_width_mm=1000.0 * ball["width"],
        heel_width_mm=1000.0 * heel["width"], ball_girth_mm=1000.0 * girth,
        instep_height_mm=1000.0 * float(instep[2]), arch_height_mm=1000.0 * float(arch[2]),
        side=side, side_source=source, axis=(float(frame.axis[0]), float(frame.axis[1]), 0.0),
        landmarks={k: tuple(float(c) for c in p) for k, p in lm.items()}, settings=settings,
        arch_length_mm=1000.0 * float(frame.uw(m_ball[None])[0][0]),
        arch_index=arch_index(v, f, frame.origin, frame.axis, settings.footprint_height)[0])


def foot_frame(v: np.ndarray, f: np.ndarray, settings: MeasureSettings) -> FootFrame:
    """The heel-to-toe frame: footprint principal axis, oriented so the leg is at the heel."""
    axis = footprint_axis(v, f, settings.sole_height)
    leg = v[v[:, 2] > settings.leg_height]
    u = v[:, :2] @ axis
    if len(leg):
        flip = (leg[:, :2] @ axis).mean() > 0.5 * (u.min() + u.max())
    else:  # no leg: the forefoot is wider than the heel
        frame = FootFrame(np.zeros(2), axis, 1.0)
        w_lo = band_width(v, f, frame, u.min(), u.min() + 0.2 * np.ptp(u))
        w_hi = band_width(v, f, frame, u.max() - 0.4 * np.ptp(u), u.max() - 0.25 * np.ptp(u))
        flip = w_lo > w_hi
    axis = -axis if flip else axis
    u = above_skirt(v, f, settings.skirt)[:, :2] @ axis
    return FootFrame(origin=axis * u.min(), axis=axis, length=float(np.ptp(u)))


def footprint_axis(v: np.ndarray, f: np.ndarray, sole_height: float) -> np.ndarray:
    """(2,) unit major principal axis of the footprint, from exact triangle area moments."""
    cross = face_cross(v, f)
    tri = v[f]
    sole = (cross[:, 2] < 0) & (tri[:, :, 2].max(axis=1) <= v[:, 2].min() + sole_height)
    if not np.any(sole):  # an open sole (e.g. SfM never saw it): the whole mesh's floor projection
        sole = cross[:, 2] != 0
    t2 = tri[sole][:, :, :2]
    area = 0.5 * np.abs(cross[sole, 2])
    s = t2.sum(axis=1)
    total = area.sum()
    mean = (area[:, None] * s / 3.0).sum(axis=0) / total
    second = np.einsum("n,nij->ij", area / 12.0,
                       np.einsum("nki,nkj->nij", t2, t2) + np.einsum("ni,nj->nij", s, s))
    cov = second / total - np.outer(mean, mean)
    evals, evecs = np.linalg.eigh(cov)
    return evecs[:, np.argmax(evals)]


def _side(v, frame: FootFrame, ball: dict, side: str) -> tuple[str, str]:
    """Right foot: the longest toe lies on the +w (left-of-axis) side of the ball's middle;
    a toe within 1 mm of the middle (a symmetric shape) counts as right."""
    if side != "auto":
        return side, "given"
    u, w = frame.uw(v)
    _, wb = frame.uw(np.stack([ball["max"], ball["min"]]))
    return ("left" if w[np.argmax(u)] < wb.mean() - 1e-3 else "right"), "auto"


# ---- CLI ------------------------------------------------------------------------------------
USAGE = """usage: python -m reconstruct.measure mesh=PATH [out=DIR] [side=right|left|auto]

Measure a foot mesh (OBJ or PLY, metres, world frame: floor Z = 0, sole on it). Prints the
measurements in mm and writes DIR/measurements.json and DIR/landmarks.png (top and side
views with the landmarks). DIR defaults to 'measure' beside the mesh. side=auto (default)
finds the big-toe side from the longest toe.
"""


@dataclass(frozen=True)
class MeasureArgs:
    """mesh: the foot mesh (OBJ/PLY, metres, floor Z = 0); out: output folder (None:
    ``measure`` beside the mesh); side: right | left | auto (from the longest toe)."""
    mesh: Optional[str] = None
    out: Optional[str] = None
    side: str = "auto"

    def validate(self) -> None:
        if not self.mesh:
            raise ValueError("mesh=PATH is required (python -m reconstruct.measure --help)")
        if self.side not in ("right", "left", "auto"):
            raise ValueError(f"side must be right, left or auto, got {self.side!r}")


#: what a human foot in metres measures (mm): length, height of the mesh kept by the cut, and
#: length / ball width
PLAUSIBLE = {"length": (150.0, 350.0), "height": (30.0, 200.0), "aspect": (1.8, 4.5)}


def check_units(verts: np.ndarray, where: str) -> None:
    """ValueError saying what was found when the mesh's footprint is not foot-sized in metres
    (before measuring: a mesh in millimetres would be cut at 0.1 mm)."""
    span = 1000.0 * float(np.ptp(np.asarray(verts)[:, :2], axis=0).max())
    if not 100.0 <= span <= 500.0:
        unit = " (millimetres? meshes are read as metres)" if span > 5000 else \
               " (centimetres or another scale?)" if span < 100 else ""
        raise ValueError(f"{where}: the mesh spans {span:.1f} mm across; a foot spans 150-350 mm{unit}")


def check_plausible(verts: np.ndarray, m: Measurements, where: str) -> None:
    """ValueError saying what was found when the mesh is not a foot in metres."""
    length, height = m.length_mm, 1000.0 * float(np.ptp(verts[:, 2]))
    aspect = m.length_mm / max(m.ball_width_mm, 1e-9)
    found = f"{where}: length {length:.1f} mm, height {height:.1f} mm, length/width {aspect:.2f}"
    lo, hi = PLAUSIBLE["length"]
    if not lo <= length <= hi:
        hint = " (millimetres? meshes are read as metres)" if length > hi else ""
        raise ValueError(f"{found}: a foot is {lo:.0f}-{hi:.0f} mm long{hint}")
    if not PLAUSIBLE["height"][0] <= height <= PLAUSIBLE["height"][1]:
        raise ValueError(f"{found}: a foot mesh is {PLAUSIBLE['height'][0]:.0f}-{PLAUSIBLE['height'][1]:.0f} mm high")
    if not PLAUSIBLE["aspect"][0] <= aspect <= PLAUSIBLE["aspect"][1]:
        raise ValueError(f"{found}: a foot is {PLAUSIBLE['aspect'][0]}-{PLAUSIBLE['aspect'][1]} times longer than wide")


def load_foot_mesh(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """A mesh file for measuring; ValueError naming the file when it is not a triangle mesh."""
    if not path.is_file():
        raise FileNotFoundError(f"mesh not found: {path}")
    if path.stat().st_size == 0:
        raise ValueError(f"{path}: the file is empty")
    verts, faces = load_mesh(path)
    if len(faces) == 0:
        raise ValueError(f"{path}: {len(verts)} points and no faces: measure needs a surface mesh")
    return verts, faces


def main(argv=None) -> int:
    with cli_errors():
        args = from_cli(MeasureArgs, sys.argv[1:] if argv is None else argv, USAGE)
        mesh = Path(args.mesh)
        verts, faces = load_foot_mesh(mesh)
        check_units(verts, str(mesh))
        m = measure(verts, faces, side=args.side)
        check_plausible(verts, m, str(mesh))
        out = Path(args.out) if args.out else mesh.parent / "measure"
        _write(out, mesh, verts, faces, m, draw_landmarks)
    for key in ("length", "ball_width", "heel_width", "ball_girth", "instep_height", "arch_height"):
        print(f"{key:>14}: {getattr(m, key + '_mm'):7.1f} mm")
    print(f"{'side':>14}: {m.side} ({m.side_source})\nwrote {out / 'measurements.json'} "
          f"and {out / 'landmarks.png'}")
    return 0


def _write(out: Path, mesh: Path, verts, faces, m: Measurements, draw_landmarks) -> None:
    out.mkdir(parents=True, exist_ok=True)
    write_json_atomic(out / "measurements.json", {"mesh": str(mesh), **m.to_dict()}, indent=2)
    draw_landmarks(verts, faces, m, out / "landmarks.png")


if __name__ == "__main__":
    raise SystemExit(main())
