"""Clutter objects (distractors) on the floor, built from their spec with :mod:`synth.blender`."""
from __future__ import annotations

import hashlib
import math
import tempfile
from pathlib import Path

import numpy as np
import trimesh
from PIL import Image

from foot.board import BOARDS, board_image
from foot.io.atomic import atomic_path
from synth import blender as B
from synth.leg import leg_meshes, strip_uv


def distractor_mesh(shape: str, size) -> tuple[np.ndarray, np.ndarray]:
    """(V, 3), (F, 3) of a box / ball / cylinder with half-extents ``size`` (3,) metres, centred
    on the origin (a ball's radius is ``size[0]``, a cylinder's too, along Z); ValueError for
    another shape."""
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


def placed_distractor(d: dict) -> tuple[np.ndarray, np.ndarray]:
    """World-frame (V, 3) metres, (F, 3) of a distractor spec (:func:`synth.spec.sample_distractors`:
    turned by ``yaw_deg`` degrees about Z, its centre at ``location`` (3,))."""
    v, f = distractor_mesh(d["shape"], d["size"])
    c, s = math.cos(math.radians(d["yaw_deg"])), math.sin(math.radians(d["yaw_deg"]))
    return v @ np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]]) + np.asarray(d["location"]), f


def occluder_meshes(spec: dict) -> list[tuple[np.ndarray, np.ndarray]]:
    """World-frame meshes (verts (V, 3) metres, faces (F, 3)) of everything in a spec that may
    hide the foot: its leg and trouser, and the distractors (no ``bpy``: the geometry Blender
    is given)."""
    leg = spec["foot"].get("leg")
    out = list(leg_meshes(leg).values()) if leg is not None else []
    return out + [placed_distractor(d) for d in spec.get("distractors", [])]


def add_distractors(specs: list[dict]) -> list:
    """Create the clutter objects of distractor specs (Object Index 0, so they occlude but
    never label); returns them."""
    bpy = B.require_bpy()
    out = []
    for i, d in enumerate(specs):
        v, f = placed_distractor(d)
        ob = B.new_mesh_object(f"distractor{i}", v, f)
        ob.pass_index = 0
        mat = bpy.data.materials.new(f"distractor{i}")
        bsdf = mat.node_tree.nodes["Principled BSDF"]
        bsdf.inputs["Base Color"].default_value = (*map(float, d["color"]), 1.0)
        bsdf.inputs["Roughness"].default_value = float(d["roughness"])
        ob.data.materials.append(mat)
        out.append(ob)
    return out


def add_leg(leg: dict | None, skin) -> list:
    """The leg (and trouser) of a foot spec (:mod:`synth.leg`): Object Index 0, so they
    occlude but never label. The leg wears ``skin`` (a material: the foot's own where the spec
    gives the strips' ``uv``), the trouser its colour. Returns the objects ([] without a leg)."""
    if leg is None:
        return []
    bpy = B.require_bpy()
    out = []
    for name, (v, f) in leg_meshes(leg).items():
        uv = strip_uv(leg, f) if name == "leg" else None
        ob = B.new_mesh_object(name, v, f, *(uv or (None, None)))
        ob.pass_index = 0
        if name == "leg":
            ob.data.materials.append(skin)
        else:
            mat = bpy.data.materials.new(name)
            bsdf = mat.node_tree.nodes["Principled BSDF"]
            bsdf.inputs["Base Color"].default_value = (*map(float, leg["trouser"]["color"]), 1.0)
            bsdf.inputs["Roughness"].default_value = float(leg["trouser"]["roughness"])
            ob.data.materials.append(mat)
        out.append(ob)
    return out


#: height of the paper sheet's top (m): between the floor (synth.render.FLOOR_Z) and the sole
SHEET_Z = -0.5e-4


def sheet_corners(sheet: dict | None) -> np.ndarray | None:
    """(4, 3) world corners (metres) of a spec's sheet as Blender places it (at :data:`SHEET_Z`,
    between the sole and the floor), or None for no sheet."""
    if sheet is None:
        return None
    v = np.array(sheet["corners"], float)
    v[:, 2] = SHEET_Z
    return v


def add_sheet(sheet: dict | None) -> list:
    """The paper sheet of a scene spec (:func:`synth.spec.sheet_spec`: ``corners`` (4, 3) world
    metres), a matte white quad at height :data:`SHEET_Z` under the foot (Object Index 0); a
    printed marker frame (``foot.board.BOARDS``) carries its markers as an image texture, a
    PNG cached in the temp folder. Returns ``[object]``, or [] for no sheet."""
    if sheet is None:
        return []

    bpy = B.require_bpy()
    v = sheet_corners(sheet)
    uv = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])  # corners (-L,-W) (L,-W) (L,W) (-L,W)
    faces = np.array([[0, 1, 2], [0, 2, 3]])
    ob = B.new_mesh_object("sheet", v, faces, uv=uv, face_uv=faces)
    ob.pass_index = 0
    mat = bpy.data.materials.new("paper")
    bsdf = mat.node_tree.nodes["Principled BSDF"]
    bsdf.inputs["Base Color"].default_value = (0.85, 0.85, 0.83, 1.0)
    bsdf.inputs["Roughness"].default_value = 0.9
    if sheet["kind"] in BOARDS:
        tex = mat.node_tree.nodes.new("ShaderNodeTexImage")
        tex.image = bpy.data.images.load(str(_board_png(BOARDS[sheet["kind"]])))
        tex.interpolation = "Closest"
        mat.node_tree.links.new(tex.outputs["Color"], bsdf.inputs["Base Color"])
    ob.data.materials.append(mat)
    return [ob]


def _board_png(board) -> Path:
    """The board's printable image as a PNG in the temp folder, made once per board layout
    (the name carries a digest of the board's definition, so a changed board is redrawn)."""
    digest = hashlib.sha256(repr(board).encode()).hexdigest()[:12]
    path = Path(tempfile.gettempdir()) / f"foot_{board.name}_{digest}.png"
    if not path.is_file():
        with atomic_path(path, ".png") as tmp:
            Image.fromarray(board_image(board)).save(tmp, format="PNG")
    return path
