"""Baking = fitting FIND: TOC error against the known correspondence and surface distance.

For the 8 stand-in scans (FIND feet remeshed to their own topology; their correspondence is
known) and for out-of-model feet (the project's procedural feet, which FIND did not generate:
no correspondence, so only the fit's surface distance), on this machine:

    python -m benchmarks.bake [out_of_model=4]
"""
from __future__ import annotations

import sys
import time
from dataclasses import dataclass

import numpy as np

from foot.config import from_cli
from foot.errors import cli_errors
from foot.model.fit import fit_to_surface
from foot.model.numpy_model import default_model
from foot.standins.scans import ensure_scans, load_baked, load_scan, transfer
from foot.standins.shapegen import out_of_model_foot, sample_factors


def _row(name, side, toc_mm, dist_mm, secs) -> str:
    toc = "-" if toc_mm is None else f"{np.median(toc_mm):.2f} / {np.percentile(toc_mm, 95):.2f}"
    return (f"| {name} | {side} | {toc} | {np.median(dist_mm):.3f} / {np.percentile(dist_mm, 95):.3f} | "
            f"{secs:.1f} |")


@dataclass(frozen=True)
class BakeArgs:
    """The benchmark's arguments."""

    out_of_model: int = 4
    """Procedural (out-of-model) feet to fit after the 8 stand-in scans."""


def main(argv=None) -> None:
    with cli_errors():
        args = from_cli(BakeArgs, sys.argv[1:] if argv is None else argv, __doc__)
    model = default_model()
    box = (model.toc_hi - model.toc_lo) * 1000
    print("| scan | side | TOC error median / p95 (mm) | surface distance median / p95 (mm) | fit s |")
    print("|---|---|---|---|---|")
    for folder in ensure_scans(model=model):
        scan, truth = load_scan(folder), np.load(folder / "truth.npz")
        t0 = time.perf_counter()
        fit = fit_to_surface(model, scan.mesh.verts, scan.mesh.faces, scan.side)
        secs = time.perf_counter() - t0
        out = transfer(model, fit, scan.mesh.verts, 2)
        err = np.linalg.norm((out["toc"] - truth["toc"]) * box, axis=1)
        print(_row(folder.name, scan.side, err, out["surface_dist"] * 1000, secs))
        assert np.allclose(load_baked(folder)["toc"].shape, out["toc"].shape)
    rng = np.random.default_rng(0)
    for k, factors in enumerate(sample_factors(rng, args.out_of_model)):
        side = ("right", "left")[k % 2]
        v, f = out_of_model_foot(factors, side)
        t0 = time.perf_counter()
        fit = fit_to_surface(model, v, f, side)
        secs = time.perf_counter() - t0
        print(_row(f"procedural {k}", side, None, transfer(model, fit, v, 2)["surface_dist"] * 1000, secs))


if __name__ == "__main__":
    main()
