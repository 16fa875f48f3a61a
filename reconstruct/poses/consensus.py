"""Which cameras posed from a plain sheet agree with each other, from the foot's TOC.

Each photo's camera comes from its own sighting of the sheet (``reconstruct.poses.sheet_fit``),
so a sighting that took a piece of the sheet, or the sheet's edge where the foot hides it, for
the sheet gives one wrong camera whatever the other photos show. On a pale floor that can be
a third of them (photos_unseen s7006, a Letter sheet: 2 of 6 cameras 20-60 deg off, and the
silhouettes' half-turn check could not judge). Two right cameras triangulate the TOC matches
they share onto the foot, which stands on the sheet; a grossly wrong one puts them behind a
camera, under the floor or far away. So each pair of cameras that shares at least
``min_shared`` matches votes, from those two cameras alone:

- it agrees when at least ``agree_share`` of its points lie in the box over the sheet (the
  sheet's rectangle grown by ``margin_m``, from ``margin_m / 5`` below the floor to ``top_m``
  above) and their median reprojection error (the worse photo's) is at most ``max_px``
  (:class:`reconstruct.poses.config.AgreeConfig`);
- it disagrees otherwise;

and a camera is kept when its agreeing pairs outnumber its disagreeing ones, left out when
they do not. A camera that shares too few matches with every other gets no vote (``kept``
None): the silhouettes decide (``reconstruct.poses.reference``; a wrong one of s7006 and a
right one of s7008 had none). Two views pin a camera only up to what their epipolar geometry
shows: one moved along its line of sight (a sheet taken for one twice its size) or turned
10 deg about the foot keeps its pairs' points in the box and within the pixels a predicted
TOC scatters by (right pairs of photos_unseen: 1-11 px), so it is not caught here.

Frames: the sheet's (metres, origin at its centre, X along the long side, Z up, floor Z = 0);
cameras OpenCV world-to-camera as everywhere.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from foot.geometry.camera import Camera
from reconstruct.config import MatchConfig
from reconstruct.poses.config import AgreeConfig
from reconstruct.matching import Tracks, match_views
from reconstruct.triangulate import reprojection_errors, triangulate
from reconstruct.views import View


@dataclass(frozen=True)
class PairVote:
    """One pair's vote: ``shared`` matches, ``inside`` the share of their points in the box,
    ``median_px`` the median reprojection error, ``agrees``."""

    shared: int
    inside: float
    median_px: float
    agrees: bool


def in_box(X: np.ndarray, sheet_m: tuple[float, float], margin_m: float, top_m: float) -> np.ndarray:
    """(N,) bool: the points (N, 3) lie over the sheet grown by ``margin_m``, between
    ``margin_m / 5`` below the floor and ``top_m`` above it."""
    half = np.asarray(sheet_m, float) / 2 + margin_m
    return (np.abs(X[:, :2]) <= half).all(axis=1) & (X[:, 2] >= -margin_m / 5) & (X[:, 2] <= top_m)


def pair_vote(tracks: Tracks, i: int, j: int, cameras: list[Camera], sheet_m: tuple[float, float],
              cfg: AgreeConfig) -> PairVote | None:
    """The vote of cameras ``i`` and ``j`` from the tracks seen in both (triangulated from
    those two alone), or None when they share fewer than ``cfg.min_shared``."""
    both = tracks.valid[:, i] & tracks.valid[:, j]
    if both.sum() < cfg.min_shared:
        return None
    uv = tracks.uv[both][:, [i, j]]
    seen = np.ones(uv.shape[:2], bool)
    pair = [cameras[i], cameras[j]]
    X = triangulate(uv, seen, pair)
    err = reprojection_errors(X, uv, seen, pair)
    inside = float(np.mean(in_box(X, sheet_m, cfg.margin_m, cfg.top_m) & np.isfinite(err).all(axis=1)))
    median = float(np.median(np.max(err, axis=1)))
    return PairVote(int(both.sum()), inside, median, inside >= cfg.agree_share and median <= cfg.max_px)


def camera_votes(cameras: list[Camera], views: list[View], sheet_m: tuple[float, float],
                 cfg: AgreeConfig, match_cfg: MatchConfig, rng: np.random.Generator) -> dict[str, dict]:
    """Per camera name, its votes (module doc): ``{"agree": [names], "disagree": [names],
    "kept": True | False | None}`` (None: no pair voted). ``views`` holds every camera's view
    by name (its masks and TOC; its own camera is replaced)."""
    by_name = {v.name: v for v in views}
    tracks = match_views([replace(by_name[c.name], camera=c) for c in cameras], match_cfg, rng)
    votes = {c.name: {"agree": [], "disagree": []} for c in cameras}
    for i in range(len(cameras)):
        for j in range(i + 1, len(cameras)):
            vote = pair_vote(tracks, i, j, cameras, sheet_m, cfg)
            if vote is None:
                continue
            key = "agree" if vote.agrees else "disagree"
            votes[cameras[i].name][key].append(cameras[j].name)
            votes[cameras[j].name][key].append(cameras[i].name)
    for v in votes.values():
        v["kept"] = len(v["agree"]) > len(v["disagree"]) if v["agree"] or v["disagree"] else None
    return votes
