"""Skin material: the scan's texture, a multiplicative tint, roughness and subsurface."""
from __future__ import annotations

from synth.blender import require_bpy
from synth.shaders.toc import add_toc_aov


#: linear RGB of an untextured skin
DEFAULT_SKIN = (0.80, 0.56, 0.45)


def skin_material(texture_path: str | None, tint, roughness: float, subsurface: float,
                  name: str = "skin", base=DEFAULT_SKIN):
    """Principled skin; ``tint`` (3,) multiplies the texture (or a default skin colour).

    Args:
        texture_path: the scan's texture image, or None for the plain skin tone ``base``.
        tint: (3,) linear RGB multiplier.
        roughness: Principled roughness in [0, 1].
        subsurface: subsurface weight in [0, 1] (radius ~ skin's red-heavy scatter, 3 mm scale).
        base: (3,) linear RGB of the plain skin.
    Returns:
        the new material (with the TOC AOV); ValueError naming a texture Blender cannot load.
    """
    bpy = require_bpy()
    mat = bpy.data.materials.new(name)
    nt = mat.node_tree
    nodes, links = nt.nodes, nt.links
    bsdf = nodes["Principled BSDF"]
    mix = nodes.new("ShaderNodeMix")
    mix.data_type = "RGBA"
    mix.blend_type = "MULTIPLY"
    mix.inputs["Factor"].default_value = 1.0
    mix.inputs[7].default_value = (*map(float, tint), 1.0)  # B (colour)
    if texture_path:
        tex = nodes.new("ShaderNodeTexImage")
        tex.image = load_image(texture_path, colorspace="sRGB")
        links.new(tex.outputs["Color"], mix.inputs[6])  # A (colour)
    else:
        mix.inputs[6].default_value = (*map(float, base), 1.0)
    links.new(mix.outputs[2], bsdf.inputs["Base Color"])
    bsdf.inputs["Roughness"].default_value = float(roughness)
    bsdf.inputs["Subsurface Weight"].default_value = float(subsurface)
    bsdf.inputs["Subsurface Radius"].default_value = (1.0, 0.35, 0.2)
    bsdf.inputs["Subsurface Scale"].default_value = 0.003
    add_toc_aov(nt)
    return mat


def load_image(path: str, colorspace: str = "sRGB"):
    """Load an image datablock (re-used when already loaded); raise naming the file on failure."""
    bpy = require_bpy()
    try:
        img = bpy.data.images.load(str(path), check_existing=True)
    except RuntimeError as e:
        raise ValueError(f"Blender cannot load image {path}: {e}") from e
    img.colorspace_settings.name = colorspace
    return img
