"""A printed ArUco marker frame for metric scale and the floor plane.

The user stands on a printed sheet whose border carries ArUco markers (OpenCV's 4x4
dictionary): the foot covers the middle, the markers around it stay in view. The board's
frame: metres, origin at the sheet's centre, X along its long side, Y along the short side,
Z up out of the paper, so the sheet lies in the floor plane Z = 0. Pure geometry here, and
the printable picture (:func:`board_image`, drawn with OpenCV's marker generator).
"""
from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np


@dataclass(frozen=True)
class Board:
    """A marker frame printed on one sheet.

    Attributes:
        name: the key in :data:`BOARDS` (``board=`` on the command line).
        sheet_m: (long, short) paper size in metres (A3: 0.420 x 0.297).
        marker_m: printed side of one marker (black border included), metres.
        margin_m: white space between the paper's edge and the markers, metres.
        per_long, per_short: markers along a long / short side, corners counted on both.
        dictionary: the OpenCV predefined dictionary name (``cv2.aruco.DICT_*``).
    """

    name: str
    sheet_m: tuple[float, float]
    marker_m: float
    margin_m: float
    per_long: int
    per_short: int
    dictionary: str = "DICT_4X4_50"

    def centres(self) -> np.ndarray:
        """(M, 2) marker centres (board frame, metres), in id order: around the border,
        counter-clockwise from the corner at (-X, -Y)."""
        half = np.array(self.sheet_m) / 2 - self.margin_m - self.marker_m / 2
        xs = np.linspace(-half[0], half[0], self.per_long)
        ys = np.linspace(-half[1], half[1], self.per_short)
        bottom = [(x, -half[1]) for x in xs]
        right = [(half[0], y) for y in ys[1:]]
        top = [(x, half[1]) for x in xs[::-1][1:]]
        left = [(-half[0], y) for y in ys[::-1][1:-1]]
        return np.array(bottom + right + top + left)

    def corners(self) -> np.ndarray:
        """(M, 4, 3) marker corners in the board frame (Z = 0), in OpenCV's order: top-left,
        top-right, bottom-right, bottom-left of the marker as printed (image rows down = -Y)."""
        h = self.marker_m / 2
        offs = np.array([[-h, h], [h, h], [h, -h], [-h, -h]])
        c = self.centres()[:, None, :] + offs[None]
        return np.concatenate([c, np.zeros(c.shape[:2] + (1,))], axis=-1)

    @property
    def ids(self) -> np.ndarray:
        return np.arange(len(self.centres()))


#: boards that ``board=`` names (A3 landscape: the foot fits between the markers)
BOARDS = {
    "aruco_a3": Board("aruco_a3", (0.420, 0.297), marker_m=0.040, margin_m=0.010,
                      per_long=7, per_short=5),
}


@dataclass(frozen=True)
class Sheet:
    """A plain sheet of paper (no markers): its four corners are the reference, in the same
    frame as a board's (origin at the centre, X along the long side, sheet at Z = 0).
    Which way round it lies comes from the foot on it (``reconstruct.poses.sheet``)."""

    name: str
    sheet_m: tuple[float, float]

    def corners(self) -> np.ndarray:
        """(1, 4, 3) the sheet's corners (-X, -Y), (+X, -Y), (+X, +Y), (-X, +Y), as one
        four-cornered "marker" with id 0."""
        L, W = self.sheet_m[0] / 2, self.sheet_m[1] / 2
        return np.array([[[-L, -W, 0.0], [L, -W, 0.0], [L, W, 0.0], [-L, W, 0.0]]])

    @property
    def ids(self) -> np.ndarray:
        return np.arange(1)


#: plain paper sizes that ``board=`` also names (ISO A4, US Letter)
PAPER = {"a4": Sheet("a4", (0.297, 0.210)), "letter": Sheet("letter", (0.2794, 0.2159))}
#: every reference a user can stand on: the marker boards and plain paper
REFERENCES = {**BOARDS, **PAPER}
#: reference sheets a user stands on for metric scale: (long, short) side in metres
#: (plain paper and every printed marker frame: ``sheet=a4``, ``sheet=aruco_a3``)
SHEETS = {name: ref.sheet_m for name, ref in REFERENCES.items()}


def board_image(board: Board, px_per_m: float = 4000.0) -> np.ndarray:
    """The printable sheet as an (H, W) uint8 image, rows along -Y, columns along +X
    (``px_per_m`` 4000 is about 100 dpi; print it at 100 % scale)."""
    w, h = (int(round(s * px_per_m)) for s in board.sheet_m)
    img = np.full((h, w), 255, np.uint8)
    side = int(round(board.marker_m * px_per_m))
    dictionary = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, board.dictionary))
    for i, (x, y) in zip(board.ids, board.centres()):
        marker = cv2.aruco.generateImageMarker(dictionary, int(i), side)
        col = int(round((x + board.sheet_m[0] / 2) * px_per_m)) - side // 2
        row = int(round((board.sheet_m[1] / 2 - y) * px_per_m)) - side // 2
        img[row:row + side, col:col + side] = marker
    return img
