"""``python -m reconstruct.poses``: the cameras of photos taken without calibration.

A shim: ``--help`` and the checks of the keys need only :class:`reconstruct.poses.args.PosesArgs`;
the work (:func:`reconstruct.poses.command.run_poses`: torch, pycolmap, OpenCV) is imported once
they pass.
"""
import sys

from foot.config import from_cli
from foot.errors import cli_errors

from reconstruct.poses.args import PosesArgs

USAGE = """usage: python -m reconstruct.poses scene=DIR [inputs=pred|oracle] [focal_px=F] [overwrite=false]
       [board=aruco_a3] [poses_from=auto|toc|board]

Camera poses of photos taken without calibration, from the TOC correspondences of their
predictions (DIR/pred/NAME.exr): writes DIR/cameras.json, DIR/sparse/0 (COLMAP text model)
and DIR/poses.json, in the world frame of the mean FIND foot (metres, floor Z = 0). With
board=NAME in view the cameras come from the board's markers (metric, floor from the sheet)
unless poses_from=toc."""


def main(argv: list[str] | None = None) -> None:
    """``python -m reconstruct.poses scene=DIR [inputs=pred|oracle] [focal_px=F] [pose.KEY=V]``."""
    with cli_errors():
        args = from_cli(PosesArgs, sys.argv[1:] if argv is None else argv, USAGE)
        from reconstruct.poses.command import run_poses  # noqa: PLC0415  (dispatch, after the keys are checked: torch, pycolmap, +1.5 s on --help)

        report = run_poses(args)
    print(f"registered {len(report['registered'])} views ({report['reprojection_px']:.2f} px), "
          f"{report['side']} foot; left out: {report['unregistered'] or 'none'}")
    if report['warning']:
        print(f"warning: {report['warning']}", file=sys.stderr)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
