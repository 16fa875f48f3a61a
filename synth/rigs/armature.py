"""A Blender armature built from a scan's ``baked.npz`` and posed with the 5 foot angles.

Skinning convention (the one of :func:`foot.standins.scans.pose_scan`): bone ``b`` has its joint
``joints[b]`` (scan frame, metres) and a world-aligned rest frame; its local rotation is the
axis-angle ``sum_d z_p[d] * pose_map[d, b]`` about the joint, composed down the ``parents``
chain, and vertices blend the bones' transforms with ``weights (V, B)`` (linear blend
skinning). Blender reproduces it with bones whose rest matrix is a pure translation to the
joint (head at the joint, tail along +Y, roll 0), local pose rotations in that frame, vertex
groups named after the bones and an Armature modifier (LBS, no preserve-volume).
"""
from __future__ import annotations

import numpy as np

from synth.blender import require_bpy, scene

BONE_LENGTH = 0.02  # metres; irrelevant to the deformation, only the head position matters


def build_rig(mesh_ob, joints: np.ndarray, parents: np.ndarray, weights: np.ndarray,
              bone_names, min_weight: float = 0.0):
    """Create an armature for ``mesh_ob`` and bind it with vertex groups.

    Args:
        mesh_ob: the scan's mesh object (object frame = scan frame).
        joints: (B, 3) joint positions in the scan frame, metres.
        parents: (B,) parent bone index, -1 for the root (parents precede children).
        weights: (V, B) skinning weights (rows sum to 1).
        bone_names: B names.
        min_weight: weights at or below this are left out of the vertex groups.
    Returns:
        the armature object (same world matrix as the mesh; re-set both together).
    Raises:
        ValueError when the shapes disagree with B bones and the mesh's V vertices, or a
        parent does not precede its child.
    """
    bpy = require_bpy()
    joints = np.asarray(joints, dtype=np.float64)
    weights = np.asarray(weights, dtype=np.float64)
    names = [str(n) for n in bone_names]
    B = len(names)
    if joints.shape != (B, 3) or len(parents) != B or weights.shape[1] != B:
        raise ValueError(f"rig: joints {joints.shape}, parents {len(parents)}, weights "
                         f"{weights.shape} disagree with {B} bones")
    if weights.shape[0] != len(mesh_ob.data.vertices):
        raise ValueError(f"rig: {weights.shape[0]} weight rows for "
                         f"{len(mesh_ob.data.vertices)} vertices of {mesh_ob.name}")
    arm = bpy.data.armatures.new(mesh_ob.name + "_rig")
    arm_ob = bpy.data.objects.new(mesh_ob.name + "_rig", arm)
    scene().collection.objects.link(arm_ob)
    _edit_bones(arm_ob, joints, parents, names)
    for ob in (arm_ob, mesh_ob):
        ob.matrix_world = mesh_ob.matrix_world.copy()
    _vertex_groups(mesh_ob, weights, names, min_weight)
    mod = mesh_ob.modifiers.new("Armature", "ARMATURE")
    mod.object = arm_ob
    mod.use_vertex_groups = True
    mod.use_bone_envelopes = False
    mod.use_deform_preserve_volume = False
    for pb in arm_ob.pose.bones:
        pb.rotation_mode = "AXIS_ANGLE"
    return arm_ob


def _edit_bones(arm_ob, joints, parents, names) -> None:
    bpy = require_bpy()
    view_layer = bpy.context.view_layer
    view_layer.objects.active = arm_ob
    bpy.ops.object.mode_set(mode="EDIT")
    try:
        eb = arm_ob.data.edit_bones
        bones = []
        for b, name in enumerate(names):
            bone = eb.new(name)
            bone.head = tuple(joints[b])
            bone.tail = tuple(joints[b] + (0.0, BONE_LENGTH, 0.0))
            bone.roll = 0.0
            bone.use_connect = False
            bone.use_deform = True
            if parents[b] >= 0:
                if parents[b] >= b:
                    raise ValueError(f"rig: bone {name} has parent {parents[b]} >= its index {b}")
                bone.parent = bones[parents[b]]
            bones.append(bone)
    finally:
        bpy.ops.object.mode_set(mode="OBJECT")


def _vertex_groups(mesh_ob, weights, names, min_weight: float) -> None:
    mesh_ob.vertex_groups.clear()
    for b, name in enumerate(names):
        vg = mesh_ob.vertex_groups.new(name=name)
        col = weights[:, b]
        idx = np.nonzero(col > min_weight)[0]
        # vertices sharing one weight go in one call; the rest one by one
        vals, inv = np.unique(col[idx], return_inverse=True)
        order = np.argsort(inv, kind="stable")
        groups = np.split(idx[order], np.cumsum(np.bincount(inv, minlength=len(vals)))[:-1])
        for w, members in zip(vals, groups):
            vg.add(members.tolist(), float(w), "REPLACE")


def pose_rig(arm_ob, pose_map: np.ndarray, z_p, bone_names) -> None:
    """Set the 5 pose angles ``z_p`` (5,) radians: bone b's axis-angle ``sum_d z_p[d] pose_map[d, b]``.

    ``pose_map`` is (5, B, 3); ``bone_names`` the B names used by :func:`build_rig`.
    ValueError when ``pose_map`` does not fit ``z_p``.
    """
    pose_map = np.asarray(pose_map, dtype=np.float64)
    z_p = np.asarray(z_p, dtype=np.float64)
    if pose_map.ndim != 3 or pose_map.shape[0] != len(z_p) or pose_map.shape[2] != 3:
        raise ValueError(f"pose_map {pose_map.shape} does not fit z_p of length {len(z_p)}")
    aa = np.einsum("d,dbk->bk", z_p, pose_map)
    for b, name in enumerate(bone_names):
        pb = arm_ob.pose.bones[str(name)]
        v = aa[b]
        angle = float(np.linalg.norm(v))
        axis = (v / angle) if angle > 1e-12 else np.array([0.0, 0.0, 1.0])
        pb.rotation_axis_angle = (angle, *map(float, axis))
