"""The keys of ``python -m pipeline.photos`` (:class:`PhotosConfig`): what its ``--help`` lists
and its checks need, and what :mod:`pipeline.photos_run` runs with."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

from foot.board import REFERENCES


@dataclass(frozen=True)
class PhotosConfig:
    """images: folder of photos (JPEG or PNG, any size); out: output folder; ckpt: predictor
    checkpoint (None: the shipped one); method: which reconstruction becomes ``foot.ply``
    (sfm, o or sfm+o; all three are run and measured; ``o``, FOCUS-O's fit, is the default:
    on the photos benchmark's 20 sheet runs of 2026-12-25 its mesh was 2.73 mm from the true
    foot against the hybrid's 3.56 (median chamfer), nearer on 19 of them, and on 15 of 19
    with the true cameras); long_side: photos are resized to this (pixels);
    min_photos: fewer is an error; threads: threads of every step; board: what the foot stands
    on (``foot.board.REFERENCES``): the printed ArUco frame aruco_a3 (print
    ``docs/board_aruco_a3.png`` at 100 %) or a plain sheet of paper (a4, letter), which gives
    the cameras, the metric scale and the floor; None = cameras from TOC matches and scale
    from the mean FIND foot."""
    images: Optional[str] = None
    out: Optional[str] = None
    ckpt: Optional[str] = None
    method: str = "o"
    long_side: int = 640
    min_photos: int = 3
    threads: int = 2
    board: Optional[str] = None

    def validate(self) -> None:
        """Raise ValueError for missing images/out, an unknown method or board, long_side < 64."""
        if not self.images or not self.out:
            raise ValueError("images=DIR and out=DIR are required (python -m pipeline.photos --help)")
        if self.method not in ("sfm", "o", "sfm+o"):
            raise ValueError(f"method must be sfm, o or sfm+o, got {self.method!r}")
        if self.long_side < 64:
            raise ValueError(f"long_side must be >= 64, got {self.long_side}")
        if self.board is not None and self.board not in REFERENCES:
            raise ValueError(f"board must be one of {sorted(REFERENCES)} or null, got {self.board!r}")
