"""TOC shading: the per-vertex ``TOC`` attribute written into the ``TOC`` AOV.

The AOV is COLOR typed: Cycles accumulates ``sum(w * toc)`` in RGB and the covered filter
weight in alpha, so a filtered render gives ``toc = rgb / alpha`` (an average over the pixel
footprint); the label pass (1 spp, point filter, see :mod:`synth.render`) gives exact
pixel-centre values.
"""
from __future__ import annotations

from synth.blender import TOC_AOV, TOC_ATTR, require_bpy


def add_toc_aov(node_tree) -> None:
    """Add ``Attribute(TOC) -> AOV Output(TOC)`` to a material's node tree."""
    nodes, links = node_tree.nodes, node_tree.links
    attr = nodes.new("ShaderNodeAttribute")
    attr.attribute_type = "GEOMETRY"
    attr.attribute_name = TOC_ATTR
    aov = nodes.new("ShaderNodeOutputAOV")
    aov.aov_name = TOC_AOV
    links.new(attr.outputs["Vector"], aov.inputs["Color"])


def toc_emission_material(name: str = "toc_emission"):
    """A new material emitting the TOC as colour (a TOC-only 'beauty' render, for previews),
    with the TOC AOV; returns it."""
    bpy = require_bpy()
    mat = bpy.data.materials.new(name)
    nt = mat.node_tree
    nt.nodes.clear()
    out = nt.nodes.new("ShaderNodeOutputMaterial")
    em = nt.nodes.new("ShaderNodeEmission")
    attr = nt.nodes.new("ShaderNodeAttribute")
    attr.attribute_type = "GEOMETRY"
    attr.attribute_name = TOC_ATTR
    nt.links.new(attr.outputs["Vector"], em.inputs["Color"])
    nt.links.new(em.outputs["Emission"], out.inputs["Surface"])
    add_toc_aov(nt)
    return mat
