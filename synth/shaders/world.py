"""World lighting: an HDR environment map, or Blender 5.0's procedural sky, plus lights."""
from __future__ import annotations

import math

import numpy as np

from synth.blender import require_bpy, scene
from synth.shaders.skin import load_image

SKY_TYPES = ("SINGLE_SCATTERING", "MULTIPLE_SCATTERING", "PREETHAM", "HOSEK_WILKIE")
#: strength multiplier per sky model so that strength 1 gives a mid-grey floor of ~0.3-0.5
#: (linear) at 45 deg sun under the 'Standard' view (measured: the scattering models are
#: physical, ~30x brighter, and cost ~1 CPU-s of precomputation per render)
SKY_GAIN = {"SINGLE_SCATTERING": 0.03, "MULTIPLE_SCATTERING": 0.025, "PREETHAM": 1.0, "HOSEK_WILKIE": 7.0}


def world_from_spec(spec: dict, name: str = "world"):
    """Build and assign the scene world; returns it.

    ``spec`` is ``{"kind": "hdri", "path", "rotation_deg", "strength", "tint" (3,) white
    balance}`` or ``{"kind": "sky",
    "sky_type", "sun_elevation_deg", "sun_rotation_deg", "turbidity", "strength"}``: angles in
    degrees (the HDRI turned about world Z), strength a multiplier (the sky's times
    :data:`SKY_GAIN`). HDRIs use MANUAL importance sampling at 256 px (AUTOMATIC costs
    ~1.3 CPU-s per render here). ValueError for an unknown kind or an unloadable HDRI.
    """
    bpy = require_bpy()
    world = bpy.data.worlds.new(name)
    nt = world.node_tree
    bg = nt.nodes["Background"]
    bg.inputs["Strength"].default_value = float(spec["strength"])
    if spec["kind"] == "hdri":
        env = nt.nodes.new("ShaderNodeTexEnvironment")
        env.image = load_image(spec["path"], colorspace="Linear Rec.709")
        coord = nt.nodes.new("ShaderNodeTexCoord")
        mapping = nt.nodes.new("ShaderNodeMapping")
        mapping.inputs["Rotation"].default_value = (0.0, 0.0, math.radians(spec["rotation_deg"]))
        nt.links.new(coord.outputs["Generated"], mapping.inputs["Vector"])
        nt.links.new(mapping.outputs["Vector"], env.inputs["Vector"])
        tint = nt.nodes.new("ShaderNodeMix")
        tint.data_type, tint.blend_type = "RGBA", "MULTIPLY"
        tint.inputs["Factor"].default_value = 1.0
        tint.inputs[7].default_value = (*map(float, spec.get("tint", (1.0, 1.0, 1.0))), 1.0)
        nt.links.new(env.outputs["Color"], tint.inputs[6])
        nt.links.new(tint.outputs[2], bg.inputs["Color"])
        world.cycles.sampling_method = "MANUAL"
        world.cycles.sample_map_resolution = 256
    elif spec["kind"] == "sky":
        sky = nt.nodes.new("ShaderNodeTexSky")
        sky.sky_type = spec["sky_type"]
        bg.inputs["Strength"].default_value = float(spec["strength"]) * SKY_GAIN[spec["sky_type"]]
        sky.sun_elevation = math.radians(spec["sun_elevation_deg"])
        sky.sun_rotation = math.radians(spec["sun_rotation_deg"])
        if spec["sky_type"] in ("PREETHAM", "HOSEK_WILKIE"):
            sky.turbidity = float(spec["turbidity"])
            sky.sun_direction = _sun_direction(spec["sun_elevation_deg"], spec["sun_rotation_deg"])
        nt.links.new(sky.outputs["Color"], bg.inputs["Color"])
        world.cycles.sampling_method = "MANUAL"
        world.cycles.sample_map_resolution = 256
    else:
        raise ValueError(f"unknown world kind {spec['kind']!r} (hdri or sky)")
    scene().world = world
    return world


def black_world(name: str = "label_world"):
    """A black, cheap world (no sky precomputation, no importance map) for the label pass,
    made once and reused; returns it (not assigned)."""
    bpy = require_bpy()
    world = bpy.data.worlds.get(name) or bpy.data.worlds.new(name)
    world.node_tree.nodes["Background"].inputs["Color"].default_value = (0.0, 0.0, 0.0, 1.0)
    world.cycles.sampling_method = "NONE"
    world.use_fake_user = True
    return world


def _sun_direction(elevation_deg: float, rotation_deg: float) -> tuple[float, float, float]:
    e, r = math.radians(elevation_deg), math.radians(rotation_deg)
    return (math.cos(e) * math.sin(r), math.cos(e) * math.cos(r), math.sin(e))


def add_lights(lights: list[dict]) -> list:
    """Add area/point lights ``{"type": "AREA" | "POINT", "location" (3,) world metres,
    "energy" watts, "color" (3,) linear RGB, "size" metres (an area light's side, a point
    light's radius)}``, each aimed at the world origin; return the objects."""
    bpy = require_bpy()
    out = []
    for i, L in enumerate(lights):
        data = bpy.data.lights.new(f"light{i}", L["type"])
        data.energy = float(L["energy"])
        data.color = tuple(map(float, L["color"]))
        if L["type"] == "AREA":
            data.size = float(L["size"])
        else:
            data.shadow_soft_size = float(L["size"])
        ob = bpy.data.objects.new(f"light{i}", data)
        scene().collection.objects.link(ob)
        ob.location = tuple(map(float, L["location"]))
        # aim at the origin (the foot): -Z of the light towards the target
        d = -np.asarray(L["location"], dtype=np.float64)
        ob.rotation_mode = "QUATERNION"
        from mathutils import Vector  # noqa: PLC0415 - ships with bpy

        ob.rotation_quaternion = Vector(tuple(d)).to_track_quat("-Z", "Y")
        out.append(ob)
    return out
