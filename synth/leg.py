"""The lower leg above the template's cut (pure numpy, no ``bpy``).

FIND's template ends in a flat cap at the ankle cut; in a phone photo the shin goes on out of
the frame, often into a trouser hem. A leg is an open elliptic tube that starts just inside
the cap and rises along the cap's normal; an optional trouser is a wider open tube around it.
Both are Object Index 0, so they occlude the foot but never label it (the paper's labelling:
TOC and foot mask only on the template's surface).

A leg spec is JSON-ready: ``{"centre" (3,), "axes" (3, 3) rows u, v, n (n = up the leg),
"radii" (2,) m, "start" m (<= 0), "length" m, "flare", "trouser": null | {"start", "scale",
"color" (3,), "roughness"}}``. World frame, metres. The shin axis is +Z of the rest pose
carried by the cap's rotation; the cross-section turns from the cap's ellipse to a round
calf (times ``flare``) over :data:`ROUND_M`; the tubes are closed at the top.
"""
from __future__ import annotations

import numpy as np

#: vertices whose TOC z lies within this of the top belong to the cap (TOC units)
CAP_BAND = 0.01
#: segments around the tube and rings along it
SEGMENTS, RINGS = 32, 8
#: the tube starts this far below the cap plane (m) and this much narrower than the cap
INSET_M, INSET_SCALE = 0.002, 0.96
#: height over which the leg's section turns from the cap's ellipse to round, metres
ROUND_M = 0.06


def _kabsch(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(3, 3) proper rotation R that best maps centred points ``a`` onto ``b`` (b ~ a R^T)."""
    u, _, vt = np.linalg.svd((b - b.mean(0)).T @ (a - a.mean(0)))
    d = np.sign(np.linalg.det(u @ vt))
    return u @ np.diag([1.0, 1.0, d]) @ vt


def cap_frame(world_verts: np.ndarray, rest_verts: np.ndarray, toc: np.ndarray):
    """The leg's frame on the posed cap: base centre (3,), axes (3, 3) rows u, v, n (n up
    the shin), radii (2,), the start height (m, <= 0: below the cap's highest point the tube
    runs inside the foot) and the cap's vertex ids.

    Args:
        world_verts: (V, 3) posed world-frame vertices of the scan, metres.
        rest_verts: (V, 3) the same at the rest pose (the shin is +Z there).
        toc: (V, 3) TOC; the cap is where TOC z is within :data:`CAP_BAND` of its max.
    """
    ids = np.nonzero(toc[:, 2] >= toc[:, 2].max() - CAP_BAND)[0]
    if len(ids) < 8:
        raise ValueError(f"the scan has no cap at its top ({len(ids)} vertices within {CAP_BAND} of TOC z max)")
    p, q = world_verts[ids], rest_verts[ids]
    n = _kabsch(q, p) @ np.array([0.0, 0.0, 1.0])
    centre = p.mean(0)
    flat = (p - centre) - np.outer((p - centre) @ n, n)
    _, _, vt = np.linalg.svd(flat, full_matrices=False)
    u = vt[0] - (vt[0] @ n) * n
    u /= np.linalg.norm(u)
    v = np.cross(n, u)
    axes = np.stack([u, v, n])
    radii = np.percentile(np.abs(flat @ axes[:2].T), 98, axis=0)
    start = -float(((p - centre) @ n).max()) - INSET_M
    return centre, axes, radii, start, ids


def sample_leg(rng, world_verts, rest_verts, toc, length, trouser_prob: float) -> dict:
    """A random leg spec (see module doc) on the posed scan's cap."""
    centre, axes, radii, start, _ = cap_frame(*(np.asarray(x, float) for x in (world_verts, rest_verts, toc)))
    trouser = None
    if rng.random() < trouser_prob:
        dark = rng.uniform(0.02, 0.35)
        trouser = {"start": float(rng.uniform(0.03, 0.2)), "scale": float(rng.uniform(1.3, 1.9)),
                   "color": (dark * rng.uniform(0.6, 1.4, 3)).clip(0, 1).tolist(),
                   "roughness": float(rng.uniform(0.6, 1.0))}
    return {"centre": centre.tolist(), "axes": axes.tolist(), "radii": radii.tolist(), "start": start,
            "length": float(rng.uniform(*length)), "flare": float(rng.uniform(1.2, 1.6)),
            "trouser": trouser}


def tube(centre, axes, radii_at, start: float, stop: float) -> tuple[np.ndarray, np.ndarray]:
    """An open elliptic tube along ``axes[2]`` from ``start`` to ``stop`` metres past ``centre``.

    ``radii_at(h)`` gives the (2,) radii at height ``h``. Returns (RINGS * SEGMENTS + 1, 3)
    vertices (ring-major, then the top centre) and outward-wound (F, 3) faces, closed at
    the top, open at the bottom.
    """
    centre, axes = np.asarray(centre, float), np.asarray(axes, float)
    ang = 2 * np.pi * np.arange(SEGMENTS) / SEGMENTS
    verts = []
    for h in np.linspace(start, stop, RINGS):
        r = radii_at(h)
        verts.append(centre + h * axes[2] + np.outer(np.cos(ang) * r[0], axes[0])
                     + np.outer(np.sin(ang) * r[1], axes[1]))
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
    """``{"leg": (V, F)}`` plus ``"trouser"`` when the spec has one (world frame, metres)."""
    radii = np.asarray(leg["radii"], float) * INSET_SCALE
    L, flare = float(leg["length"]), float(leg["flare"])
    round_r = np.full(2, np.sqrt(radii[0] * radii[1]))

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
    r_max = float(np.max(leg["radii"])) * float(leg["flare"]) * (float(tr["scale"]) if tr else 1.0)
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
