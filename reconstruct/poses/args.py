"""The keys of ``python -m reconstruct.poses`` (:class:`PosesArgs`): what its ``--help`` lists and
its checks need, without the work (:mod:`reconstruct.poses.command`)."""
from __future__ import annotations

from dataclasses import dataclass, field

from foot.board import REFERENCES

from reconstruct.poses.config import PoseConfig


@dataclass(frozen=True)
class PosesArgs:
    """scene: a folder of photos (``images/`` or ``rgb/``) and their ``pred/`` (or ``oracle/``)
    EXRs, without cameras; inputs: pred | oracle; focal_px: prior focal length of every view
    (None: from EXIF, else ``pose.focal_ratio`` times the long side); overwrite: replace an
    existing cameras.json; seed: sampling seed; board: what the foot stands on
    (``foot.board.REFERENCES``: the printed marker frame aruco_a3, or plain paper a4 /
    letter), which fixes the metric scale and the floor, None = scale from the mean FIND
    foot; poses_from: where the cameras come from: toc (TOC matches and COLMAP's mapper; a
    board then only fixes scale and floor), board (the board's markers or the sheet's
    sides alone: works with coarse predictions), auto = toc, and with
    a board in view the board's cameras when the TOC ones fail or disagree with it
    (``pose.board_max_rms_mm``); pose: :class:`reconstruct.poses.config.PoseConfig`."""
    scene: str | None = None
    inputs: str = "pred"
    focal_px: float | None = None
    board: str | None = None
    poses_from: str = "auto"
    overwrite: bool = False
    seed: int = 0
    pose: PoseConfig = field(default_factory=PoseConfig)

    def validate(self) -> None:
        if not self.scene:
            raise ValueError("scene=DIR is required (python -m reconstruct.poses --help)")
        if self.inputs not in ("pred", "oracle"):
            raise ValueError(f"inputs must be pred or oracle, got {self.inputs!r}")
        if self.poses_from not in ("auto", "toc", "board"):
            raise ValueError(f"poses_from must be auto, toc or board, got {self.poses_from!r}")
        if self.poses_from == "board" and self.board is None:
            raise ValueError("poses_from=board needs board=NAME (the printed board in view)")
        if self.board is not None and self.board not in REFERENCES:
            raise ValueError(f"board must be one of {sorted(REFERENCES)} or null, got {self.board!r}")
