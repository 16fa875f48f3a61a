"""The feet of ``benchmarks.reconstruction`` and their exact labels: a FIND foot, the
out-of-model procedural foot, the same with a raised medial arch; ring views ray-cast with
exact TOC, mask and normals (metres, OpenCV cameras, TOC in [0, 1]^3), and noisy copies."""
from __future__ import annotations

from dataclasses import replace

import numpy as np

from foot.geometry.raster import render_labels
from foot.model.fit import fit_to_surface
from foot.standins.scans import transfer
from foot.standins.shapegen import out_of_model_foot, sample_factors
from reconstruct.views import View
from tests.helpers.synthetic import ring_cameras

#: foot=arched: how far foot.standins.shapegen.raise_arch lifts the procedural foot's medial arch (m)
ARCH_LIFT = 0.02


def make_foot(model, foot: str, rng: np.random.Generator):
    """(verts, faces, per-vertex TOC, description) of the benchmark foot (see module doc)."""
    if foot == "find":
        c_s, c_p = rng.uniform(-2, 2, 3), rng.uniform(-2, 2, 3)
        v, f = model.posed(model.shape.latent(c_s), model.pose.latent(c_p),
                           [0.0, 0.0, rng.uniform(-0.5, 0.5)], level=3)
        v[:, 2] -= v[:, 2].min()
        return v, f, model.surface_toc(3), f"FIND foot (level 3), shape {np.round(c_s, 2).tolist()} std"
    lift = ARCH_LIFT if foot == "arched" else 0.0
    v, f = out_of_model_foot(sample_factors(rng, 1)[0], "right", voxel=0.001, faces=88000, arch_lift=lift)
    fit = fit_to_surface(model, v, f, "right")
    what = "procedural (out-of-model) foot" + (f", medial arch raised {1000 * lift:.0f} mm" if lift else "")
    return v, f, transfer(model, fit, v, 2)["toc"], what + ", TOC baked by a FIND fit"


def label_scene(foot, n_views: int):
    """The foot seen by ``n_views`` ring cameras, exact labels: (views, cameras, unseen (V,)
    bool over the gt vertices: on no face any camera sees)."""
    v, f, toc = foot
    target = (float(v[:, 0].mean()), float(v[:, 1].mean()), 0.05)
    cams = ring_cameras(n_views, target=target, radius=0.45, elevations=(35.0, 55.0))
    views, seen = [], np.zeros(len(v), bool)
    for cam in cams:
        m = render_labels(v, f, toc, cam)
        views.append(View(camera=cam, mask=np.asarray(m["mask"]) > 0.5,
                          toc=np.asarray(m["toc"], np.float32), normal=np.asarray(m["normal"], np.float32)))
        seen[f[np.unique(m["face"][m["face"] >= 0])].ravel()] = True
    return views, cams, ~seen


def noisy_views(views, std: float, rng: np.random.Generator):
    """Views with Gaussian TOC noise of ``std`` (TOC units), declared as their toc_std."""
    out = []
    for v in views:
        toc = np.clip(v.toc + rng.normal(0, std, v.toc.shape), 0, 1) * v.mask[..., None]
        out.append(replace(v, toc=toc.astype(np.float32),
                           toc_std=np.where(v.mask[..., None], std, 0.0).repeat(3, -1).astype(np.float32)))
    return out
