"""Clutter objects (distractors) on the floor, built from their spec with :mod:`synth.blender`."""
from __future__ import annotations

import math

import numpy as np

from synth import blender as B


def distractor_mesh(shape: str, size) -> tuple[np.ndarray, np.ndarray]:
    """(V, 3), (F, 3) of a box / ball / cylinder with half-extents ``size`` (3,) metres, centred."""
    import trimesh  # noqa: PLC0415

    sx, sy, sz = map(float, size)
    if shape == "box":
        m = trimesh.creation.box(extents=(2 * sx, 2 * sy, 2 * sz))
    elif shape == "ball":
        m = trimesh.creation.icosphere(subdivisions=3, radius=sx)
    elif shape == "cylinder":
        m = trimesh.creation.cylinder(radius=sx, height=2 * sz, sections=32)
    else:
        raise ValueError(f"unknown distractor shape {shape!r} (box, ball, cylinder)")
    return np.asarray(m.vertices), np.asarray(m.faces)


def add_distractors(specs: list[dict]) -> list:
    """Create the clutter objects (Object Index 0, so they occlude but never label)."""
    bpy = B.require_bpy()
    out = []
    for i, d in enumerate(specs):
        v, f = distractor_mesh(d["shape"], d["size"])
        c, s = math.cos(math.radians(d["yaw_deg"])), math.sin(math.radians(d["yaw_deg"]))
        v = v @ np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]]) + np.asarray(d["location"])
        ob = B.new_mesh_object(f"distractor{i}", v, f)
        ob.pass_index = 0
        mat = bpy.data.materials.new(f"distractor{i}")
        bsdf = mat.node_tree.nodes["Principled BSDF"]
        bsdf.inputs["Base Color"].default_value = (*map(float, d["color"]), 1.0)
        bsdf.inputs["Roughness"].default_value = float(d["roughness"])
        ob.data.materials.append(mat)
        out.append(ob)
    return out
