"""synth.leg (pure numpy): the leg's first ring follows the ankle, its strips wear the foot's skin."""
from __future__ import annotations

import numpy as np
import pytest

from synth.leg import RINGS, SEGMENTS, cap_frame, cap_uv, leg_meshes, strip_uv


def test_leg_starts_as_wide_as_the_ankle_below_the_cap():
    """The cap is a thin strip of the template's cut; the leg's first ring follows the scan's
    section just below it (a rounded-rectangle ankle 90 x 58 mm here), so no step shows."""
    t = np.linspace(0, 2 * np.pi, 200, endpoint=False)
    ring = np.stack([0.045 * np.sign(np.cos(t)) * np.abs(np.cos(t)) ** 0.6,
                     0.029 * np.sign(np.sin(t)) * np.abs(np.sin(t)) ** 0.6], 1)
    rings = [np.c_[ring * (1 + 0.3 * (0.14 - z)), np.full(len(t), z)] for z in np.linspace(0.10, 0.14, 21)]
    strip = np.c_[np.linspace(-0.04, 0.04, 20), np.zeros(20), np.full(20, 0.1405)]  # the narrow cap
    verts = np.concatenate(rings + [strip])
    toc = np.c_[np.zeros((len(verts), 2)), (verts[:, 2] - 0.10) / 0.0405]
    centre, axes, radii, start, ids, profile = cap_frame(verts, verts, toc)
    assert len(ids) == 20 and profile.shape == (SEGMENTS,)
    assert 0.040 < radii[0] < 0.05 and 0.025 < radii[1] < 0.033  # the ankle's, not the strip's
    leg = {"centre": centre.tolist(), "axes": axes.tolist(), "radii": radii.tolist(), "profile": profile.tolist(),
           "start": start, "length": 0.3, "flare": 1.3, "trouser": None}
    first = leg_meshes(leg)["leg"][0][:SEGMENTS] - centre
    got = np.hypot(*(first @ axes[:2].T).T)
    ang = np.arctan2(*(first @ axes[:2].T).T[::-1])
    below = rings[-3][:, :2] - centre[:2]  # the section 4 mm below the cap
    want = np.array([np.hypot(*below[np.argmin(np.abs((np.arctan2(below[:, 1], below[:, 0]) - a + np.pi)
                                                      % (2 * np.pi) - np.pi))]) for a in ang])
    assert np.all(np.abs(got / want - 1) < 0.12), np.round(got / want, 2)


def test_leg_wears_the_skin_the_foot_has_where_they_join():
    """Each strip of the leg takes the texture coordinate of the scan's section just below the
    cap at the strip's angle, so the colour runs on across the cut; every face of the tube
    names its strip's UV."""
    t = np.linspace(0, 2 * np.pi, 96, endpoint=False)
    zs = np.linspace(0.10, 0.14, 21)
    verts = np.concatenate([np.c_[0.04 * np.cos(t), 0.04 * np.sin(t), np.full(len(t), z)] for z in zs])  # u = angle
    faces = np.arange(len(verts)).reshape(-1, 3)  # any faces: cap_uv reads each vertex's corner
    uv = np.c_[t[np.arange(len(verts)) % len(t)] / (2 * np.pi), np.repeat(zs, len(t))]
    centre, axes = np.array([0.0, 0.0, 0.14]), np.eye(3)
    got = cap_uv(verts, faces, uv, faces, centre, axes)
    mid = (np.arange(SEGMENTS) + 0.5) / SEGMENTS
    assert got.shape == (SEGMENTS, 2)
    assert np.abs(got[:, 0] - mid).max() < 1.0 / len(t)  # the strip's angle
    assert np.all((got[:, 1] >= 0.14 - 0.008 - 1e-9) & (got[:, 1] <= 0.14 - 0.002 + 1e-9))  # the band below the cap
    leg = {"centre": centre.tolist(), "axes": axes.tolist(), "radii": [0.04, 0.03], "start": -0.002,
           "length": 0.3, "flare": 1.3, "trouser": None, "uv": got.tolist()}
    v, f = leg_meshes(leg)["leg"]
    uv_rows, face_uv = strip_uv(leg, f)
    assert face_uv.shape == f.shape and len(uv_rows) == SEGMENTS
    # a face's strip is the ring angle of its first vertex (ring-major, then angle)
    assert np.array_equal(face_uv[:, 0], f[:, 0] % SEGMENTS)
    assert strip_uv({**leg, "uv": None}, f) is None
    with pytest.raises(ValueError, match="faces"):
        strip_uv(leg, f[:-1])
    assert len(f) == SEGMENTS * (2 * (RINGS - 1) + 1)
