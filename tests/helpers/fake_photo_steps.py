"""Stand-ins for the photos command's steps, for tests and the photos soak: quick, and each
writes what the real step writes (predictions, poses, meshes, measurements).

    python -m tests.helpers.fake_photo_steps STEP key=value ...      # one fake step
    python -m tests.helpers.fake_photo_steps photos images=DIR out=DIR   # pipeline.photos with them

``FAKE_STEP_S`` (seconds, default 0.3) is how long each step sleeps first, so a kill can land
inside it; ``FAKE_FAIL=STEP`` makes that step end with ``error: STEP failed on purpose`` and
``FAKE_CRASH=STEP`` with a raw traceback. The photos mode runs the real
:func:`pipeline.photos.main` (staging, swap, signals, children), only the steps' commands change.
"""
from __future__ import annotations

import json
import os
import sys
import time
from pathlib import Path

import numpy as np

STEPS = {k: f"tests.helpers.fake_photo_steps {k}" for k in ("predict", "poses", "reconstruct", "measure")}


def _args(argv: list[str]) -> dict:
    return dict(a.split("=", 1) for a in argv)


def predict(a: dict) -> None:
    """pred/NAME.exr (an elongated foot mask) for every rgb/NAME.png."""
    from PIL import Image

    from foot.io.exr import write_maps

    scene = Path(a["scene"])
    for png in sorted((scene / "rgb").glob("*.png")):
        w, h = Image.open(png).size
        yy, xx = np.mgrid[0:h, 0:w]
        mask = (((xx - w / 2) / (0.2 * w)) ** 2 + ((yy - h / 2) / (0.4 * h)) ** 2 < 1).astype(np.float32)
        toc = np.zeros((h, w, 3), np.float32)
        write_maps(scene / "pred" / f"{png.stem}.exr", {"mask": mask, "toc": toc, "toc_std": toc + 0.01,
                                                         "normal": toc, "normal_unc": mask * 5})


def poses(a: dict) -> None:
    """poses.json registering every prediction."""
    scene = Path(a["scene"])
    names = sorted(p.stem for p in (scene / "pred").glob("*.exr"))
    (scene / "poses.json").write_text(json.dumps({"registered": names, "unregistered": [], "side": "right",
                                                  "reprojection_px": 0.5, "warning": None, "pose_source": "fake"}))


def reconstruct(a: dict) -> None:
    """recon/{sfm,o,sfm+o}/mesh.ply: an ellipsoid of a foot's size."""
    from foot.io import mesh_io
    from tests.helpers.synthetic import ellipsoid

    verts, faces, _ = ellipsoid(radii=(0.13, 0.05, 0.04), subdivisions=2)
    verts = verts + np.array([0.13, 0.0, 0.04])
    for m in ("sfm", "o", "sfm+o"):
        mesh_io.save_mesh(Path(a["scene"]) / "recon" / m / "mesh.ply", verts, faces)


def measure(a: dict) -> None:
    """measure/measurements.json with a length from the number of photos (so a mixed run shows)."""
    out = Path(a["out"])
    n = len(list((Path(a["recon"]).parent / "pred").glob("*.exr")))
    out.mkdir(parents=True, exist_ok=True)
    (out / "measurements.json").write_text(json.dumps({"length_mm": 200.0 + n, "ball_width_mm": 100.0,
                                                       "settings": {"cut": 0.1}}))


def photos(argv: list[str]) -> int:
    """:func:`pipeline.photos.main` with these fake steps (``pipeline.photos_run.STEPS``)."""
    import pipeline.photos as ph
    import pipeline.photos_run as run

    run.STEPS = {k: tuple(v.split()) for k, v in STEPS.items()}
    return ph.main(argv)


def main(argv: list[str]) -> int:
    step, rest = argv[0], argv[1:]
    if step == "photos":
        return photos(rest)
    time.sleep(float(os.environ.get("FAKE_STEP_S", "0.3")))
    if os.environ.get("FAKE_CRASH") == step:
        raise IndexError("index 5 is out of bounds for axis 0 with size 5")
    if os.environ.get("FAKE_FAIL") == step:
        print(f"error: {step} failed on purpose", file=sys.stderr)
        return 2
    {"predict": predict, "poses": poses, "reconstruct": reconstruct, "measure": measure}[step](_args(rest))
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
