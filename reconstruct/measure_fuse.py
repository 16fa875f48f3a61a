"""One set of foot measurements from every reconstruction of a run, each with an error bar.

``python -m reconstruct.measure_fuse recon=DIR out=DIR [side=auto]`` measures
``DIR/{o,sfm,sfm+o}/mesh.ply`` (whichever exist) with :func:`reconstruct.measure.measure`,
then takes each measurement from the method (or the mean of the methods) that
``python -m benchmarks.measurements`` shows most accurate for it (``SOURCE``) and gives it a
one-sigma error bar from the spread of the methods (``error_bar``, calibrated on the same
benchmark). Writes ``out/measurements.json`` (values, error bars, sources, every method's
values) and ``out/landmarks.png`` (the mesh most measurements come from, cut at the
measurement height, with its landmarks and the fused values).

All values and error bars are millimetres.
"""
from __future__ import annotations

import json
import sys
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Optional

import numpy as np

from foot.config import from_cli
from foot.errors import cli_errors
from foot.io.atomic import write_json_atomic
from reconstruct.measure import check_plausible, check_units, load_foot_mesh, measure
from reconstruct.measure_png import draw_landmarks

KEYS = ("length_mm", "ball_width_mm", "heel_width_mm", "ball_girth_mm", "instep_height_mm",
        "arch_height_mm", "arch_length_mm")
METHODS = ("o", "sfm", "sfm+o")

#: Calibrated by ``python -m benchmarks.measurements scenes=6 out=outputs/bench/meas_v16
#: from_records=true more_records=[outputs/bench/pu8_v16/records.json,outputs/bench/pu9_v16/records.json]``
#: (its calibration table, leave-one-scan-out on the held-out scans scan_06 / scan_07: 24
#: runs from the predictor photo_v16, shipped 2026-12-25, with the sheet's cameras or the
#: true ones, 9 of them the measurement benchmark's 8-photo scenes and 15 the photos
#: benchmark's 8-15-photo ones; redo it when the predictor or a reconstruction changes).
#: The methods each measurement is taken from (their mean):
SOURCE = {"length_mm": ("sfm",), "ball_width_mm": ("sfm",), "heel_width_mm": ("o",),
          "ball_girth_mm": ("o",), "instep_height_mm": ("o",), "arch_height_mm": ("o",),
          "arch_length_mm": ("sfm+o",)}
#: error bar (mm, one sigma) = sqrt(FLOOR ** 2 + (SCALE * spread) ** 2) per measurement, spread = the std of
#: the two independent estimates (FOCUS-O and FOCUS-SfM; the hybrid is SfM's points again);
#: FLOOR is what the benchmark's source keeps when they agree; SCALE how far their
#: disagreement widens the bar (the calibration's least negative log-likelihood)
FLOOR = {"length_mm": 1.5, "ball_width_mm": 2.4, "heel_width_mm": 8.0, "ball_girth_mm": 9.8,
         "instep_height_mm": 4.7, "arch_height_mm": 3.1, "arch_length_mm": 3.8}
SCALE = {"length_mm": 1.0, "ball_width_mm": 1.0, "heel_width_mm": 0.5, "ball_girth_mm": 0.25,
         "instep_height_mm": 0.25, "arch_height_mm": 0.25, "arch_length_mm": 1.0}
#: what the source measures too much (mm, median over the benchmark's runs), taken off; by
#: the reconstruction's inputs (predictions are what photos give; oracle labels need none)
BIAS = {"pred": {"length_mm": -2.6, "ball_width_mm": -1.9, "heel_width_mm": 1.2, "ball_girth_mm": -3.0,
                 "instep_height_mm": -0.7, "arch_height_mm": -0.4, "arch_length_mm": 0.1},
        "oracle": {k: 0.0 for k in KEYS}}
#: the spread (mm) assumed when only one of the two is measured (a fit that failed): the
#: benchmark's RMS error of FOCUS-SfM over all its runs from predictions
UNCHECKED = {"length_mm": 5.8, "ball_width_mm": 5.3, "heel_width_mm": 8.2, "ball_girth_mm": 20.6,
             "instep_height_mm": 6.4, "arch_height_mm": 14.8, "arch_length_mm": 13.4}
#: the method a measurement without a SOURCE comes from (the photos command's default mesh)
FALLBACK = "o"


def primary_method(per: dict) -> str:
    """The measured method that ``SOURCE`` names most often: its landmarks are drawn and its
    side, axis and other values pass through (``FALLBACK``, else any, when none is there)."""
    counts = {m: sum(m in src for src in SOURCE.values()) for m in per}
    best = max(counts, key=lambda m: (counts[m], m == FALLBACK)) if counts else None
    if best is None:
        raise ValueError("measure_fuse: no mesh could be measured")
    return best if counts[best] else (FALLBACK if FALLBACK in per else best)


def measure_mesh(path: Path, side: str = "auto") -> dict:
    """``{"values": {key: mm}, "side", "measurements": Measurements}`` of one mesh file;
    ValueError when it is not a foot in metres (``reconstruct.measure``'s checks)."""
    v, f = load_foot_mesh(Path(path))
    check_units(v, str(path))
    m = measure(v, f, side=side)
    check_plausible(v, m, str(path))
    return {"values": {k: float(getattr(m, k)) for k in KEYS}, "side": m.side, "measurements": m,
            "mesh": str(path)}


def measure_meshes(recon: Path, side: str = "auto", failed: dict | None = None) -> dict:
    """{method: :func:`measure_mesh`} for each method's ``recon/METHOD/mesh.ply``; the side
    (auto) is FOCUS-O's, whose toes are the model's, else the first method's; a mesh that
    cannot be measured is left out (``failed``, when given, gets method -> why)."""
    order = [m for m in METHODS if (Path(recon) / m / "mesh.ply").is_file()]
    out: dict = {}
    for method in order:
        try:
            out[method] = measure_mesh(Path(recon) / method / "mesh.ply", side)
        except ValueError as e:
            print(f"measure_fuse: {method} mesh left out: {e}", file=sys.stderr)
            if failed is not None:
                failed[method] = str(e)
            continue
        out[method]["from_sfm"] = method != "o" and (Path(recon) / method / "points.ply").is_file()
        side = out[method]["side"] if side == "auto" else side
    return out


def spread(key: str, per: dict) -> float | None:
    """Std (mm) of FOCUS-O's and FOCUS-SfM's (else the hybrid's, when it was built on SfM's
    points: without them it is FOCUS-O's mesh) ``key``; None without both."""
    hybrid = per.get("sfm+o")
    sfm = per.get("sfm") or (hybrid if hybrid is not None and hybrid.get("from_sfm", True) else None)
    if "o" not in per or sfm is None:
        return None
    return float(np.std([per["o"]["values"][key], sfm["values"][key]]))


def error_bar(key: str, per: dict) -> float:
    """One-sigma error bar (mm) of measurement ``key`` from the methods' values in ``per``
    (:func:`measure_meshes`): ``hypot(FLOOR, SCALE * spread)``, or ``hypot(FLOOR, UNCHECKED)``
    when the two independent methods are not both there to compare."""
    s = spread(key, per)
    return float(np.hypot(FLOOR.get(key, 3.0), UNCHECKED.get(key, 12.0) if s is None else SCALE.get(key, 1.0) * s))


def inputs_of(recon: Path) -> str:
    """What the reconstructions in ``recon`` were made from (their config.json): pred or oracle."""
    for m in METHODS:
        cfg = Path(recon) / m / "config.json"
        if cfg.is_file():
            return str(json.loads(cfg.read_text()).get("inputs", "pred"))
    return "pred"


def fuse(per: dict, inputs: str = "pred", failed: dict | None = None) -> dict:
    """``{"values", "sigmas", "sources", "side"}`` from :func:`measure_meshes`' output:
    each key from its ``SOURCE`` methods (those present; else every method) less the
    benchmark's ``BIAS`` of that source for ``inputs`` (only when every source is present),
    with its bar. ValueError when ``per`` is empty, saying why of each method in ``failed``
    (:func:`measure_meshes`' method -> why), when given."""
    if not per:
        why = "; ".join(f"{m}: {e.split(': ', 1)[-1]}" for m, e in (failed or {}).items())
        raise ValueError(f"measure_fuse: no mesh could be measured ({why or 'no recon/METHOD/mesh.ply'})")
    values, sigmas, sources = {}, {}, {}
    for k in KEYS:
        want = SOURCE.get(k, (FALLBACK,))
        src = [m for m in want if m in per] or list(per)
        bias = BIAS.get(inputs, {}).get(k, 0.0) if len(src) == len(want) and set(src) <= set(want) else 0.0
        values[k] = float(np.mean([per[m]["values"][k] for m in src])) - bias
        sigmas[k] = error_bar(k, per)
        sources[k] = "+".join(src)
    primary = per[primary_method(per)]
    return {"values": values, "sigmas": sigmas, "sources": sources, "side": primary["side"]}


def to_json(per: dict, fused: dict, failed: dict | None = None) -> dict:
    """The measurements.json document: fused values at the top level (``KEY_mm``), their
    error bars (``error_bars_mm``), sources, every method's values and ``warning`` (None, or
    which mesh could not be measured and what that does to the bars)."""
    primary = per[primary_method(per)]
    m = primary["measurements"].to_dict()
    m.update(fused["values"])
    return {**m, "error_bars_mm": fused["sigmas"], "sources": fused["sources"], "primary": primary["mesh"],
            "methods": {k: p["values"] for k, p in per.items()}, "left_out": dict(failed or {}),
            "warning": _warning(per, failed or {})}


def _warning(per: dict, failed: dict) -> str | None:
    """What the page says when a method is missing: the meshes that could not be measured
    (``failed``), FOCUS-SfM left out by the reconstruction, and what that does to the bars."""
    alone = spread(KEYS[0], per) is None
    parts = ["could not measure " + ", ".join(f"{m} ({why})" for m, why in failed.items())] if failed else []
    if alone and "sfm" not in per and "sfm" not in failed:
        parts.append("FOCUS-SfM was left out by the reconstruction (too few points agree between the photos)")
    if alone:
        parts.append("with nothing to check the rest against, the error bars are the benchmark's unchecked ones")
    return "; ".join(parts) or None


USAGE = """usage: python -m reconstruct.measure_fuse recon=DIR out=DIR [side=right|left|auto]

Measure every reconstruction in DIR (o/, sfm/, sfm+o/ mesh.ply) and write one set of
measurements with error bars (mm) to OUT/measurements.json and the landmarks to OUT/landmarks.png."""


@dataclass(frozen=True)
class FuseArgs:
    """recon: folder of method folders; out: output folder; side: right | left | auto."""
    recon: Optional[str] = None
    out: Optional[str] = None
    side: str = "auto"

    def validate(self) -> None:
        if not self.recon or not self.out:
            raise ValueError("recon=DIR and out=DIR are required (python -m reconstruct.measure_fuse --help)")
        if self.side not in ("right", "left", "auto"):
            raise ValueError(f"side must be right, left or auto, got {self.side!r}")


def main(argv=None) -> int:
    with cli_errors():
        args = from_cli(FuseArgs, sys.argv[1:] if argv is None else argv, USAGE)
        failed: dict = {}
        per = measure_meshes(Path(args.recon), args.side, failed)
        fused = fuse(per, inputs_of(Path(args.recon)), failed)
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        doc = to_json(per, fused, failed)
        write_json_atomic(out / "measurements.json", doc, indent=2)
        primary = per[primary_method(per)]
        shown = replace(primary["measurements"], **fused["values"])  # the primary's landmarks, fused values
        draw_landmarks(*load_foot_mesh(Path(primary["mesh"])), shown, out / "landmarks.png")
    for k in KEYS:
        print(f"{k[:-3]:>14}: {fused['values'][k]:7.1f} +- {fused['sigmas'][k]:4.1f} mm ({fused['sources'][k]})")
    print(f"wrote {out / 'measurements.json'} and {out / 'landmarks.png'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
