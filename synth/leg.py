"""The lower leg above the template's cut (pure numpy, no ``bpy``).

FIND's template ends in a flat cap at the ankle cut; in a phone photo the shin goes on out of
the frame, often into a trouser hem. A leg is an open elliptic tube that starts just inside
the cap and rises along the cap's normal; an optional trouser is a wider open tube around it.
Both are Object Index 0, so they occlude the foot but never label it (the paper's labelling:
TOC and foot mask only on the template's surface).

A leg spec is JSON-ready: ``{"centre" (3,), "axes" (3, 3) rows u, v, n (n = up the leg),
"radii" (2,) m, "profile" (SEGMENTS,) (optional), "start" m (<= 0), "length" m, "flare",
"trouser": null | {"start", "scale", "color" (3,), "roughness"}, "uv" (SEGMENTS, 2) | null}``.
World frame, metres. ``uv`` is the scan's texture coordinate at each ring angle just below the
cap: the leg wears the foot's own material, each strip of the tube the skin the foot has at
that angle where they join, so bare skin runs on across the template's cut with no seam of
colour or texture for a predictor to stop at (the label still stops there). The
shin axis is +Z of the rest pose carried by the cap's rotation; the first ring follows the
scan's own section just below the cap (ellipse ``radii`` times ``profile`` per angle), then
the section turns round (times ``flare`` at the top) over :data:`ROUND_M`; the tubes are
closed at the top.
"""
from __future__ import annotations

import numpy as np

#: vertices whose TOC z lies within this of the top belong to the cap (TOC units)
CAP_BAND = 0.01
#: segments around the tube and rings along it
SEGMENTS, RINGS = 32, 8
#: the tube starts this far below the cap plane (m) and this much narrower than the cap
INSET_M, INSET_SCALE = 0.002, 0.96
#: the leg's base section is the scan's section this far below the cap's centre (m, from, to):
#: the cap itself is a thin strip of the template's cut, far narrower than the ankle
SECTION_BAND_M = (0.002, 0.008)
#: the first ring's reach per angle, as a multiple of the section's ellipse (min, max)
PROFILE_RANGE = (0.8, 1.15)
#: height over which the leg's section turns from the cap's ellipse to round, metres
ROUND_M = 0.06


def _kabsch(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(3, 3) proper rotation R that best maps centred points ``a`` onto ``b`` (b ~ a R^T)."""
    u, _, vt = np.linalg.svd((b - b.mean(0)).T @ (a - a.mean(0)))
    d = np.sign(np.linalg.det(u @ vt))
    return u @ np.diag([1.0, 1.0, d]) @ vt


def cap_frame(world_verts: np.ndarray, rest_verts: np.ndarray, toc: np.ndarray):
    """The leg's frame on the posed cap: base centre (3,), axes (3, 3) rows u, v, n (n up
    the shin), radii (2,) of the scan's section just below the cap (:data:`SECTION_BAND_M`;
    the ankle as wide as the foot there, so the skin runs on), the start height (m, <= 0: below the cap's highest point the tube
    runs inside the foot), the cap's vertex ids and the first ring's profile (SEGMENTS,)
    (:func:`section_profile`).

    Args:
        world_verts: (V, 3) posed world-frame vertices of the scan, metres.
        rest_verts: (V, 3) the same at the rest pose (the shin is +Z there).
        toc: (V, 3) TOC; the cap is where TOC z is within :data:`CAP_BAND` of its max.
    Raises:
        ValueError when fewer than 8 vertices form the cap.
    """
    ids = np.nonzero(toc[:, 2] >= toc[:, 2].max() - CAP_BAND)[0]
    if len(ids) < 8:
        raise ValueError(f"the scan has no cap at its top ({len(ids)} vertices within {CAP_BAND} of TOC z max)")
    p, q = world_verts[ids], rest_verts[ids]
    n = _kabsch(q, p) @ np.array([0.0, 0.0, 1.0])
    top = p.mean(0)
    start = -float(((p - top) @ n).max()) - INSET_M
    band = world_verts[section_band((world_verts - top) @ n)]
    if len(band) < 16:
        band = p  # a scan cut without a section below the cap: the cap alone
    flat = (band - top) - np.outer((band - top) @ n, n)
    mid = (flat.min(0) + flat.max(0)) / 2  # the section's box centre, in the cap's plane
    _, _, vt = np.linalg.svd(flat - flat.mean(0), full_matrices=False)
    u = vt[0] - (vt[0] @ n) * n
    u /= np.linalg.norm(u)
    axes = np.stack([u, np.cross(n, u), n])
    xy = (flat - mid) @ axes[:2].T
    radii = np.percentile(np.abs(xy), 98, axis=0)
    return top + mid, axes, radii, start, ids, section_profile(xy, radii)


def section_band(height: np.ndarray) -> np.ndarray:
    """Indices of the vertices whose ``height`` (N,) metres along the shin axis, from the cap,
    lies in :data:`SECTION_BAND_M` below it: the ankle's section the leg starts from."""
    return np.flatnonzero((height <= -SECTION_BAND_M[0]) & (height >= -SECTION_BAND_M[1]))


def angle_gap(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """|a - b| radians wrapped into [0, pi] (broadcast)."""
    return np.abs((a - b + np.pi) % (2 * np.pi) - np.pi)


def section_profile(xy: np.ndarray, radii: np.ndarray) -> np.ndarray:
    """(SEGMENTS,) how far the section ``xy`` (N, 2) metres reaches out at each of the tube's
    ring angles, as a multiple of the ellipse ``radii`` there (1 = on the ellipse; smoothed,
    within :data:`PROFILE_RANGE`): the leg's first ring follows the foot's own outline."""
    t = np.arctan2(xy[:, 1] / radii[1], xy[:, 0] / radii[0])
    reach = np.hypot(xy[:, 0] / radii[0], xy[:, 1] / radii[1])
    ang = 2 * np.pi * np.arange(SEGMENTS) / SEGMENTS
    gap = angle_gap(t[None, :], ang[:, None])
    out = np.ones(SEGMENTS)
    for j in range(SEGMENTS):
        near = reach[gap[j] <= 1.5 * np.pi / SEGMENTS]
        if len(near) >= 3:
            out[j] = np.percentile(near, 95)
    out = (np.roll(out, 1) + 2 * out + np.roll(out, -1)) / 4
    return np.clip(out, *PROFILE_RANGE)


def cap_uv(world_verts: np.ndarray, faces: np.ndarray, uv: np.ndarray, face_uv: np.ndarray,
           centre: np.ndarray, axes: np.ndarray) -> np.ndarray:
    """(SEGMENTS, 2) texture coordinates of the scan's skin where the leg joins it: for each
    strip of the tube (between ring angles j and j + 1, :func:`tube`), the UV of the scan vertex
    of the section band below the cap (:data:`SECTION_BAND_M`) nearest to the strip's middle
    angle about the leg's axis.

    Args:
        world_verts: (V, 3) posed world-frame vertices, metres; faces (F, 3) into them.
        uv: (T, 2) texture coordinates; face_uv (F, 3) each face corner's row of ``uv``.
        centre, axes: the leg's base centre (3,) and axes (3, 3) rows u, v, n (:func:`cap_frame`).
    """
    v = np.asarray(world_verts, float) - np.asarray(centre, float)
    axes = np.asarray(axes, float)
    height = v @ axes[2]
    band = section_band(height)
    if len(band) < 3:
        band = np.argsort(np.abs(height))[:64]
    vert_uv = np.zeros((len(v), 2))
    vert_uv[np.asarray(faces).ravel()] = np.asarray(uv, float)[np.asarray(face_uv).ravel()]
    ang = np.arctan2(v[band] @ axes[1], v[band] @ axes[0])
    mid = 2 * np.pi * (np.arange(SEGMENTS) + 0.5) / SEGMENTS
    return vert_uv[band[np.argmin(angle_gap(ang[None, :], mid[:, None]), axis=1)]]


def strip_uv(leg: dict, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """``(uv (SEGMENTS, 2), face_uv (F, 3))`` of a :func:`tube`'s ``faces`` (F, 3): every corner
    of a face takes its strip's ``leg["uv"]`` (None when the spec has none). A face's strip is
    the ring angle of its first vertex (the tube's vertices are ring-major, then angle)."""
    if not leg.get("uv"):
        return None
    faces = np.asarray(faces)
    want = SEGMENTS * (2 * (RINGS - 1) + 1)
    if len(faces) != want:
        raise ValueError(f"leg: {len(faces)} faces, expected a tube of {want}")
    return np.asarray(leg["uv"], float), np.repeat(faces[:, :1] % SEGMENTS, 3, axis=1)


def sample_leg(rng, world_verts, rest_verts, toc, length, trouser_prob: float,
               faces=None, uv=None, face_uv=None) -> dict:
    """A random leg spec (see module doc) on the posed scan's cap: ``world_verts``,
    ``rest_verts`` and ``toc`` (V, 3) as :func:`cap_frame` takes them, ``length`` the
    (min, max) leg length in metres, a trouser with probability ``trouser_prob``; with the
    scan's ``faces``, ``uv`` and ``face_uv`` the leg wears the skin of the foot (:func:`cap_uv`)."""
    centre, axes, radii, start, _, profile = cap_frame(*(np.asarray(x, float) for x in (world_verts, rest_verts, toc)))
    skin_uv = None if uv is None or face_uv is None else cap_uv(world_verts, faces, uv, face_uv, centre, axes)
    trouser = None
    if rng.random() < trouser_prob:
        dark = rng.uniform(0.02, 0.35)
        trouser = {"start": float(rng.uniform(0.03, 0.2)), "scale": float(rng.uniform(1.3, 1.9)),
                   "color": (dark * rng.uniform(0.6, 1.4, 3)).clip(0, 1).tolist(),
                   "roughness": float(rng.uniform(0.6, 1.0))}
    return {"centre": centre.tolist(), "axes": axes.tolist(), "radii": radii.tolist(),
            "profile": profile.round(4).tolist(), "start": start,
            "length": float(rng.uniform(*length)), "flare": float(rng.uniform(1.2, 1.6)),
            "trouser": trouser, "uv": None if skin_uv is None else skin_uv.round(5).tolist()}


def tube(centre, axes, radii_at, start: float, stop: float) -> tuple[np.ndarray, np.ndarray]:
    """An open elliptic tube along ``axes[2]`` from ``start`` to ``stop`` metres past ``centre``
    (3,), world metres; ``axes`` (3, 3) rows u, v, n.

    ``radii_at(h)`` gives the radii at height ``h``: (2,), or (SEGMENTS, 2) per ring angle. Returns (RINGS * SEGMENTS + 1, 3)
    vertices (ring-major, then the top centre) and outward-wound (F, 3) faces, closed at
    the top, open at the bottom.
    """
    centre, axes = np.asarray(centre, float), np.asarray(axes, float)
    ang = 2 * np.pi * np.arange(SEGMENTS) / SEGMENTS
    verts = []
    for h in np.linspace(start, stop, RINGS):
        r = radii_at(h)
        verts.append(centre + h * axes[2] + np.outer(np.cos(ang) * r[..., 0], axes[0])
                     + np.outer(np.sin(ang) * r[..., 1], axes[1]))
    top = len(verts) * SEGMENTS
    verts.append((centre + stop * axes[2])[None])
    j = np.arange(SEGMENTS)
    faces = []
    for i in range(RINGS - 1):
        a, b = i * SEGMENTS + j, i * SEGMENTS + (j + 1) % SEGMENTS
        c, d = a + SEGMENTS, b + SEGMENTS
        faces += [np.stack([a, b, d], 1), np.stack([a, d, c], 1)]
    last = (RINGS - 1) * SEGMENTS
    faces.append(np.stack([last + j, last + (j + 1) % SEGMENTS, np.full(SEGMENTS, top)], 1))
    return np.concatenate(verts), np.concatenate(faces)


def leg_meshes(leg: dict) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """``{"leg": (verts (V, 3), faces (F, 3))}`` plus ``"trouser"`` when the spec has one
    (world frame, metres; :func:`tube`)."""
    radii = np.asarray(leg["radii"], float) * INSET_SCALE
    L, flare = float(leg["length"]), float(leg["flare"])
    radii = np.outer(leg.get("profile") or np.ones(SEGMENTS), radii)  # (SEGMENTS, 2)
    round_r = np.full(2, np.sqrt(np.mean(radii[:, 0]) * np.mean(radii[:, 1])))

    def leg_radii(h):
        w = min(max(h, 0.0) / ROUND_M, 1.0)
        return ((1 - w) * radii + w * round_r) * (1.0 + (flare - 1.0) * max(h, 0.0) / L)

    out = {"leg": tube(leg["centre"], leg["axes"], leg_radii, float(leg["start"]), L)}
    tr = leg.get("trouser")
    if tr is not None and tr["start"] < L:
        out["trouser"] = tube(leg["centre"], leg["axes"], lambda h: leg_radii(h) * tr["scale"],
                              tr["start"], L)
    return out


#: clearance a camera keeps from the leg's (or trouser's) outer surface, metres
CAMERA_CLEARANCE_M = 0.04


def outside_leg(eye, leg: dict, clearance: float = CAMERA_CLEARANCE_M) -> np.ndarray:
    """``eye`` (3,) world metres, moved straight away from the leg's axis when it lies
    within ``clearance`` of the leg (or its trouser): a camera never sits inside the tube.

    The bound is the widest section (the flared top, times the trouser's scale)."""
    eye = np.asarray(eye, dtype=np.float64).copy()
    centre, n = np.asarray(leg["centre"], float), np.asarray(leg["axes"], float)[2]
    tr = leg.get("trouser")
    reach = max(leg.get("profile") or [1.0])
    r_max = float(np.max(leg["radii"])) * reach * float(leg["flare"]) * (float(tr["scale"]) if tr else 1.0)
    h = float(np.clip((eye - centre) @ n, float(leg["start"]), float(leg["length"])))
    foot_of = centre + h * n
    off = eye - foot_of
    d = float(np.linalg.norm(off))
    if d >= r_max + clearance:
        return eye
    radial = off - (off @ n) * n
    if np.linalg.norm(radial) < 1e-9:  # on the axis: step out along any direction across it
        radial = np.cross(n, [1.0, 0.0, 0.0] if abs(n[0]) < 0.9 else [0.0, 1.0, 0.0])
    radial /= np.linalg.norm(radial)
    return foot_of + (off @ n) * n + (r_max + clearance) * radial
