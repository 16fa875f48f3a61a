"""Does each posed photo agree with the others on where the foot is?

A camera posed from a sheet alone can be wrong while its own fit looks fine: three sides of
a rectangle fit it turned by a quarter and scaled (the long sides taken for the short ones),
and only the foot's cue tells the turns apart. The foot itself is the check: TOC tracks
(:func:`reconstruct.matching.match_views`) triangulated from two other cameras must project
onto this photo's own foot pixels. :func:`view_disagreement` gives each photo's error, the
median over the pairs of other cameras, so one wrong camera among them does not spoil it.
"""
from __future__ import annotations

from itertools import combinations

import numpy as np

from foot.geometry.camera import Camera

from reconstruct.matching import Tracks
from reconstruct.triangulate import reprojection_errors, triangulate


def view_disagreement(cameras: list[Camera], tracks: Tracks, min_tracks: int = 20) -> np.ndarray:
    """(V,) per camera k: over the pairs (i, j) of other cameras that share at least
    ``min_tracks`` tracks with it, the median of the pairs' median pixel errors of those
    tracks in k when triangulated from i and j alone; NaN where no pair allows it.

    ``tracks``: uv (M, V, 2) pixels and valid (M, V), views in the order of ``cameras``."""
    V = len(cameras)
    per_pair: list[list[float]] = [[] for _ in range(V)]
    for i, j in combinations(range(V), 2):
        both = tracks.valid[:, i] & tracks.valid[:, j]
        if both.sum() < min_tracks:
            continue
        X = triangulate(tracks.uv[both][:, [i, j]], np.ones((both.sum(), 2), bool), [cameras[i], cameras[j]])
        err = reprojection_errors(X, tracks.uv[both], tracks.valid[both], cameras)
        for k in range(V):
            seen = np.isfinite(err[:, k]) | np.isinf(err[:, k])
            if k not in (i, j) and seen.sum() >= min_tracks:
                per_pair[k].append(float(np.median(err[seen, k])))
    return np.array([np.median(p) if p else np.nan for p in per_pair])
