"""Which foot the photos show: the evidence and the decision, for poses.json.

Three sources, the first sure one wins (``PoseConfig.side_min_prob``):

1. ``"TOC orientation"``: the predicted TOC maps' handedness (:func:`foot.geometry.toc.handedness`),
   the share of foot pixels over all views whose image -> template map keeps orientation
   (a left foot; FIND's template is one). It needs no camera and holds with a coarse TOC.
2. ``"predictor"``: the network's footedness head (the views' ``left`` maps), when it has one.
3. ``"TOC fit"``: neither is sure; the side whose mirrored mean FIND foot fits the
   triangulated TOC tracks better (reconstruct.poses.toc_poses.foot_similarity).
"""
from __future__ import annotations

import numpy as np

from foot.geometry.toc import TocDecoder, handedness

from reconstruct.views import View


def _named(p_left: float | None, min_prob: float) -> str | None:
    if p_left is None:
        return None
    return "left" if p_left >= min_prob else "right" if 1.0 - p_left >= min_prob else None


def head_p_left(views: list[View]) -> float | None:
    """The footedness head's p(left): the views' mean ``left``, weighted by their foot pixels
    (None when no view has a ``left`` map)."""
    seen = [(v.left, int(v.mask.sum())) for v in views if v.left is not None and v.mask.any()]
    if not seen:
        return None
    return float(np.average([a for a, _ in seen], weights=[w for _, w in seen]))


def orientation_p_left(views: list[View], decoder: TocDecoder, max_pixels: int = 4000) -> float | None:
    """The TOC maps' p(left): the share of counted foot pixels over all views voting left
    (:func:`foot.geometry.toc.handedness`, at most ``max_pixels`` per view); None without any."""
    votes = [handedness(v.toc, v.mask, decoder, max_pixels) for v in views]
    counted = sum(n for _, n in votes)
    if counted == 0:
        return None
    return float(sum(p * n for p, n in votes if p is not None) / counted)


def decide_side(views: list[View], decoder: TocDecoder | None, min_prob: float) -> tuple[str | None, dict]:
    """The side named by the first sure source (module doc), None when only the TOC fit can
    tell, and the evidence ``{"side_source", "p_left", "p_left_orientation"}`` (p_left: the
    head's, None without one; p_left_orientation None without a decoder or foot pixels)."""
    p_orient = orientation_p_left(views, decoder) if decoder is not None else None
    p_head = head_p_left(views)
    for source, p in (("TOC orientation", p_orient), ("predictor", p_head)):
        side = _named(p, min_prob)
        if side is not None:
            return side, {"side_source": source, "p_left": p_head, "p_left_orientation": p_orient}
    return None, {"side_source": "TOC fit", "p_left": p_head, "p_left_orientation": p_orient}
