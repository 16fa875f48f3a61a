"""Floor materials: an image texture, or one of the built-in procedural kinds.

Every procedural kind builds a scalar pattern ``f in [0, 1]`` from the floor's object
coordinates (metres, after a random scale/rotation) and mixes the spec's colours ``c1 -> c2``
by it, then ``c3`` by a second, finer pattern; roughness and a small bump follow the pattern.
The kind names are plain data (:data:`FLOOR_KINDS`), so the spec sampler needs no ``bpy``.
"""
from __future__ import annotations

import math

from synth.blender import require_bpy
from synth.shaders.skin import load_image

FLOOR_KINDS = (
    "plain", "checker", "tiles_square", "tiles_brick", "planks", "wood_grain", "marble",
    "concrete", "carpet", "rug_stripes", "stone_cells", "cracked", "terrazzo", "blotchy",
    "magic", "gradient", "dots", "linoleum", "ribbed_mat", "gabor_fabric", "sand", "hex_cells",
)


def _tex(nt, kind: str, vec, **inputs):
    node = nt.nodes.new(kind)
    nt.links.new(vec, node.inputs["Vector"])
    for k, v in inputs.items():
        node.inputs[k.replace("_", " ")].default_value = v
    return node


def _math(nt, op: str, a, b=None):
    node = nt.nodes.new("ShaderNodeMath")
    node.operation = op
    for i, x in enumerate((a, b)):
        if x is None:
            continue
        if isinstance(x, (int, float)):
            node.inputs[i].default_value = float(x)
        else:
            nt.links.new(x, node.inputs[i])
    return node.outputs[0]


def _pattern(nt, kind: str, vec, aux: float):
    """The kind's scalar pattern (a node socket) and a finer detail pattern."""
    T = _tex
    noise = T(nt, "ShaderNodeTexNoise", vec, Scale=40.0, Detail=6.0).outputs["Factor"]
    if kind == "plain":
        f = _math(nt, "MULTIPLY", noise, 0.05)
    elif kind == "checker":
        f = T(nt, "ShaderNodeTexChecker", vec, Scale=1.0).outputs["Factor"]
    elif kind in ("tiles_square", "tiles_brick", "planks"):
        w, h = {"tiles_square": (0.5, 0.5), "tiles_brick": (0.5, 0.25), "planks": (1.2, 0.15)}[kind]
        b = T(nt, "ShaderNodeTexBrick", vec, Scale=1.0, Mortar_Size=0.01 + 0.02 * aux,
              Brick_Width=w, Row_Height=h, Bias=0.0)
        b.offset = 0.0 if kind == "tiles_square" else 0.5
        b.inputs["Color1"].default_value = (1, 1, 1, 1)
        b.inputs["Color2"].default_value = (0.8, 0.8, 0.8, 1)
        b.inputs["Mortar"].default_value = (0, 0, 0, 1)
        f = b.outputs["Color"]
    elif kind == "wood_grain":
        wv = T(nt, "ShaderNodeTexWave", vec, Scale=4.0, Distortion=6.0 + 6 * aux, Detail=3.0)
        wv.wave_type = "RINGS"
        f = wv.outputs["Factor"]
    elif kind == "marble":
        wv = T(nt, "ShaderNodeTexWave", vec, Scale=1.5, Distortion=12.0, Detail=8.0)
        f = _math(nt, "POWER", wv.outputs["Factor"], 3.0 + 3 * aux)
    elif kind == "concrete":
        f = T(nt, "ShaderNodeTexNoise", vec, Scale=8.0, Detail=12.0, Roughness=0.7).outputs["Factor"]
    elif kind == "carpet":
        f = T(nt, "ShaderNodeTexWhiteNoise", vec).outputs["Value"]
    elif kind == "rug_stripes":
        wv = T(nt, "ShaderNodeTexWave", vec, Scale=2.0, Distortion=0.5)
        wv.wave_profile = "SAW"
        f = wv.outputs["Factor"]
    elif kind in ("stone_cells", "terrazzo", "hex_cells"):
        vo = T(nt, "ShaderNodeTexVoronoi", vec, Scale={"stone_cells": 3.0, "terrazzo": 25.0,
                                                      "hex_cells": 4.0}[kind],
               Randomness={"hex_cells": 0.0}.get(kind, 1.0))
        f = _math(nt, "FRACT", _math(nt, "MULTIPLY", vo.outputs["Color"], 7.31 + aux))
    elif kind == "cracked":
        vo = T(nt, "ShaderNodeTexVoronoi", vec, Scale=4.0)
        vo.feature = "DISTANCE_TO_EDGE"
        f = _math(nt, "GREATER_THAN", vo.outputs["Distance"], 0.03)
    elif kind == "blotchy":
        f = T(nt, "ShaderNodeTexNoise", vec, Scale=1.0, Detail=2.0).outputs["Factor"]
    elif kind == "magic":
        f = T(nt, "ShaderNodeTexMagic", vec, Scale=1.0, Distortion=1.0 + 2 * aux).outputs["Factor"]
    elif kind == "gradient":
        g = nt.nodes.new("ShaderNodeTexGradient")
        g.gradient_type = "QUADRATIC_SPHERE"
        nt.links.new(vec, g.inputs["Vector"])
        f = _math(nt, "FRACT", g.outputs["Factor"])
    elif kind == "dots":
        vo = T(nt, "ShaderNodeTexVoronoi", vec, Scale=6.0, Randomness=0.0)
        f = _math(nt, "LESS_THAN", vo.outputs["Distance"], 0.15 + 0.2 * aux)
    elif kind == "linoleum":
        ch = T(nt, "ShaderNodeTexChecker", vec, Scale=2.0).outputs["Factor"]
        f = _math(nt, "ADD", _math(nt, "MULTIPLY", ch, 0.7), _math(nt, "MULTIPLY", noise, 0.3))
    elif kind == "ribbed_mat":
        wv = T(nt, "ShaderNodeTexWave", vec, Scale=15.0)
        wv.wave_profile = "SIN"
        f = _math(nt, "GREATER_THAN", wv.outputs["Factor"], 0.5)
    elif kind == "gabor_fabric":
        gb = T(nt, "ShaderNodeTexGabor", vec, Scale=8.0, Frequency=3.0)
        f = _math(nt, "ADD", _math(nt, "MULTIPLY", gb.outputs["Value"], 0.5), 0.5)
    elif kind == "sand":
        f = _math(nt, "ADD", _math(nt, "MULTIPLY", T(nt, "ShaderNodeTexWhiteNoise", vec)
                                   .outputs["Value"], 0.5), _math(nt, "MULTIPLY", noise, 0.5))
    else:
        raise ValueError(f"unknown floor kind {kind!r}; known: {FLOOR_KINDS}")
    return f, noise


def floor_material(spec: dict, name: str = "floor"):
    """Material for the floor from its spec: ``{"kind": K, "params": {...}}`` or ``{"kind":
    "image", "path": P, "params": {...}}``; params hold ``scale`` (1/m), ``rotation_deg``,
    ``c1 c2 c3`` (linear RGB), ``roughness``, ``bump``, ``aux`` in [0, 1]. Returns the new
    material; ValueError for an unknown kind or an image Blender cannot load."""
    bpy = require_bpy()
    p = spec["params"]
    mat = bpy.data.materials.new(name)
    nt = mat.node_tree
    bsdf = nt.nodes["Principled BSDF"]
    coord = nt.nodes.new("ShaderNodeTexCoord")
    mapping = nt.nodes.new("ShaderNodeMapping")
    mapping.inputs["Scale"].default_value = (p["scale"],) * 3
    mapping.inputs["Rotation"].default_value = (0.0, 0.0, math.radians(p["rotation_deg"]))
    mapping.inputs["Location"].default_value = (p["aux"] * 13.0, p["aux"] * 7.0, 0.0)
    nt.links.new(coord.outputs["Object"], mapping.inputs["Vector"])
    vec = mapping.outputs["Vector"]
    bsdf.inputs["Roughness"].default_value = float(p["roughness"])
    if spec["kind"] == "image":
        tex = nt.nodes.new("ShaderNodeTexImage")
        tex.image = load_image(spec["path"], colorspace="sRGB")
        tex.extension = "REPEAT"
        nt.links.new(vec, tex.inputs["Vector"])
        cast = _mix_colour(nt, None, None, p["c1"], base=tex.outputs["Color"], blend="MULTIPLY")
        nt.links.new(cast, bsdf.inputs["Base Color"])
        return mat
    f, detail = _pattern(nt, spec["kind"], vec, float(p["aux"]))
    mix = _mix_colour(nt, f, p["c1"], p["c2"])
    mix2 = _mix_colour(nt, _math(nt, "MULTIPLY", detail, 0.3), None, p["c3"], base=mix)
    nt.links.new(mix2, bsdf.inputs["Base Color"])
    bump = nt.nodes.new("ShaderNodeBump")
    bump.inputs["Strength"].default_value = float(p["bump"])
    bump.inputs["Distance"].default_value = 0.002
    nt.links.new(f, bump.inputs["Height"])
    nt.links.new(bump.outputs["Normal"], bsdf.inputs["Normal"])
    return mat


def _mix_colour(nt, factor, c_a, c_b, base=None, blend="MIX"):
    """Mix ``c_a`` (or the ``base`` socket) with colour ``c_b`` by ``factor`` (None: 1)."""
    mix = nt.nodes.new("ShaderNodeMix")
    mix.data_type, mix.blend_type = "RGBA", blend
    if factor is None:
        mix.inputs["Factor"].default_value = 1.0
    else:
        nt.links.new(factor, mix.inputs["Factor"])
    if base is not None:
        nt.links.new(base, mix.inputs[6])
    else:
        mix.inputs[6].default_value = (*map(float, c_a), 1.0)
    mix.inputs[7].default_value = (*map(float, c_b), 1.0)
    return mix.outputs[2]
