"""``python -m pipeline.photos images=DIR out=DIR``: phone photos of a foot -> a measured mesh.

Each step is the command a user would type (``sys.executable -m ...``, logs in ``OUT/logs/``):

1. the photos, upright (EXIF orientation), 8-bit RGB, resized to ``long_side``, as ``OUT/rgb/NAME.png``
2. ``python -m train.predict scene=OUT`` (the shipped checkpoint unless ``ckpt=``)
3. ``python -m reconstruct.poses scene=OUT``: cameras from the TOC matches (``OUT/cameras.json``,
   ``OUT/sparse/0`` COLMAP text model, ``OUT/poses.json``); the predictions of photos that do
   not register move to ``OUT/unregistered/``
4. ``python -m reconstruct scene=OUT method=METHOD inputs=pred``: FOCUS-SfM, FOCUS-O, hybrid
5. ``python -m reconstruct.measure_fuse``: measurements of every mesh, each taken from the
   method the measurement benchmark shows best, with error bars
6. ``OUT/foot.ply``, ``OUT/foot.stl`` (for orthotics labs), ``OUT/measurements.json`` and
   ``.csv`` with EU / UK / US / Mondopoint sizes, and ``OUT/index.html`` (photos, predictions,
   mesh views, measurements).

With ``board=aruco_a3`` (the foot standing on the printed marker frame) or ``board=a4`` /
``board=letter`` (a plain sheet of paper) the cameras, the scale and the floor come from the
board's markers or the sheet's sides, so even coarse predictions give metric poses;
without a reference in view the cameras come from TOC matches and the metric scale is the
mean FIND foot's (``OUT/poses.json`` says so and by how much it may be off).

The command owns ``out=`` (:mod:`pipeline.photos_out`): every step writes into a staging
folder beside it (``OUT`` above), swapped in whole when the run ends well, so a rerun never
mixes runs and a failed, stopped or killed run leaves the previous result. Its steps die with
it (:mod:`foot.children`); a failed step is reported by its own one-line error. Photos are
read by :func:`foot.io.photo.read_photo`; photos framed against the others (landscape among
portrait) are named in a warning (:mod:`pipeline.orientation`).

This module is the command (its keys: :class:`pipeline.photos_config.PhotosConfig`); the
steps are :mod:`pipeline.photos_run`, imported once the keys are checked.
"""
from __future__ import annotations

import sys

from foot.config import from_cli
from foot.errors import cli_errors
from pipeline.photos_config import PhotosConfig

USAGE = __doc__.split("\n\n")[0] + """

usage: python -m pipeline.photos images=DIR out=DIR [ckpt=PATH] [method=o|sfm|sfm+o] [long_side=640]
       [board=aruco_a3|a4|letter]"""


def main(argv=None) -> int:
    """``python -m pipeline.photos KEY=VALUE ...``: exit status 0, 2 on a failed step or bad
    input (one ``error:`` line), 130 on Ctrl-C."""
    with cli_errors(RuntimeError):
        cfg = from_cli(PhotosConfig, list(sys.argv[1:] if argv is None else argv), USAGE)
        from pipeline.photos_run import run_photos  # noqa: PLC0415  (dispatch, after the keys are checked: trimesh, igl, +0.5 s on --help)

        s = run_photos(cfg)
    print(f"done in {s['seconds']:.0f} s: foot length {s['length_mm']:.1f} mm, sizes {s['sizes']}; open {s['page']}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
