"""Photos turned against the others: the photos command's warning about mixed orientations.

A phone held sideways without an EXIF orientation tag gives a landscape photo whose foot lies
across the frame while the other photos, taken upright, are portrait. The predictor and the
poses then see a foot turned by 90 degrees in those views and the mesh comes out short. The
check is on what is known for sure, the frames' aspect: when the photos are a mix of portrait
and landscape, the smaller group is named (a tie names the landscape ones) and its copies are
turned a quarter turn to the others' frame, so the cameras share one frame and focal length
(the predictor reads a foot at any turn). The foot's own
direction in a frame (its predicted mask's principal axis, :func:`foot_axes`) goes to
``photos.json`` per photo as a help but is not used to warn: it differs between views of one
foot (from the side it lies across a portrait frame, from the front along it).
"""
from __future__ import annotations

from pathlib import Path
from typing import Optional

import numpy as np
from PIL import Image

from foot.io.exr import read_maps


def frame_kind(size: tuple[int, int]) -> str:
    """'landscape', 'portrait' or 'square' of a (width, height)."""
    w, h = size
    return "landscape" if w > h else "portrait" if h > w else "square"


def turned_photos(sizes: dict[str, tuple[int, int]]) -> tuple[list[str], str, str]:
    """``(names, their kind, the others' kind)`` of the photos framed against the majority
    (portrait vs landscape; square frames take no side); ``([], "", "")`` when none."""
    kinds = {n: frame_kind(s) for n, s in sizes.items()}
    land = sorted(n for n, k in kinds.items() if k == "landscape")
    port = sorted(n for n, k in kinds.items() if k == "portrait")
    if not land or not port:
        return [], "", ""
    return (port, "portrait", "landscape") if len(port) < len(land) else (land, "landscape", "portrait")


def match_frames(rgb: Path, names: list[str]) -> list[str]:
    """Turn the upright copies ``rgb/NAME.png`` framed against the majority a quarter turn to
    its frame (:func:`turn_to_majority`, overwriting them); the warning lines saying so (none or one)."""
    turned, kind, other = turned_photos(frame_sizes(rgb, names))
    if not turned:
        return []
    turn_to_majority(rgb, turned)
    return [f"{len(turned)} of {len(names)} photos are {kind} ({', '.join(turned)}) and the others "
            f"{other}: their copies were turned a quarter turn to {other} (one phone, one frame for "
            "the cameras; the predictor reads a foot at any turn); if the foot looks wrong, take them "
            "upright (or leave them out) and run again"]


def frame_sizes(rgb: Path, names: list[str]) -> dict[str, tuple[int, int]]:
    """{name: (width, height)} of the copies ``rgb/NAME.png``."""
    sizes = {}
    for n in names:
        with Image.open(Path(rgb) / f"{n}.png") as im:
            sizes[n] = im.size
    return sizes


def turn_to_majority(rgb: Path, names: list[str]) -> None:
    """Turn the copies ``rgb/NAME.png`` a quarter turn (counter-clockwise) in place (the PNGs
    are overwritten). A turned
    pinhole photo is a photo of the same lens, so every camera then shares one frame and one
    focal length (the sheet fit estimates one per frame size)."""
    for n in names:
        path = Path(rgb) / f"{n}.png"
        with Image.open(path) as im:
            turned = im.transpose(Image.Transpose.ROTATE_90)
        turned.save(path)


def mask_axis_deg(mask: np.ndarray, threshold: float = 0.5) -> Optional[float]:
    """The angle (degrees in [0, 90], 0 = along the frame's height, 90 = across it) of the
    principal axis of a mask's (H, W) pixels above ``threshold``; None for fewer than 10 pixels
    or a round blob (axes within a factor 1.2 in variance)."""
    ys, xs = np.nonzero(np.asarray(mask) > threshold)
    if len(xs) < 10:
        return None
    cov = np.cov(np.stack([xs, ys]).astype(np.float64))
    vals, vecs = np.linalg.eigh(cov)
    if vals[1] < 1.2 * max(vals[0], 1e-9):
        return None
    vx, vy = vecs[:, 1]
    return float(np.degrees(np.arctan2(abs(vx), abs(vy))))


def foot_axes(pred: Path, names: list[str]) -> dict[str, Optional[float]]:
    """``{name: mask_axis_deg}`` (degrees, rounded to 0.1) of the predictions ``pred/NAME.exr`` that exist."""
    out = {}
    for n in names:
        path = Path(pred) / f"{n}.exr"
        if path.is_file():
            axis = mask_axis_deg(read_maps(path)["mask"])
            out[n] = None if axis is None else round(axis, 1)
    return out
