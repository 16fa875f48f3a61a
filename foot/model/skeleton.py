"""The 5-DoF rig of the foot model (FIND's template): bones, skinning weights, pose map, LBS.

The rig articulates scans in Blender, as the paper rigs its scans; FIND itself has no
skeleton. Joints are placed on FIND's template (a left foot, world frame after the model's
placement: heel at x = 0, sole on z = 0, medial side -y), read off its mean shape; FIND's
lesser toes are one block, so toes 2-5 share it by their distance to four toe axes.

Bones (world-aligned rest frames, each rotating about its joint):

* 0 ``foot``: the root; it does not move relative to the model frame (the sole stays down);
* 1 ``leg``: the lower leg above the ankle; ankle pitch, yaw and roll turn it;
* 2-6 ``hallux`` ... ``toe5``: each toe about its MTP joint (extension/flexion, abduction).

Pose z_p = (pitch, yaw, roll, toe_flex, toe_abd) in radians. Positive pitch is
dorsiflexion (shin tilts towards the toes), positive yaw is internal (medial) rotation of the
foot, positive roll is inversion (sole turns medially), positive toe_flex is extension (toes
up), positive toe_abd spreads the toes. Since the foot is the root, the leg carries the
inverse of the foot's motion. Bone b's local axis-angle is ``sum_d z_p[d] * pose_map[d, b]``.
"""
from __future__ import annotations

import numpy as np

#: template frame -> rig frame: a translation (the mean FIND foot's heel near x = 0, sole on z = 0)
RIG_T = np.array([0.130, 0.0, 0.0547])
#: rig frame -> world frame: a turn about z by PLACE_YAW (radians) that puts the mean foot's
#: footprint axis on X, then PLACE_SHIFT (metres): heel at x = 0, sole on z = 0, centred in y
PLACE_YAW = -0.19994336
PLACE_SHIFT = np.array([0.00366207, 0.0321, -0.00086625])
#: toe name, MTP joint (x, y, z), tip (x, y, z), radius; native (left) foot, rig frame, metres
TOES: tuple[tuple[str, tuple[float, float, float], tuple[float, float, float], float], ...] = (
    ("hallux", (0.192, -0.016, 0.024), (0.258, -0.010, 0.022), 0.0130),
    ("toe2", (0.188, 0.008, 0.021), (0.248, 0.012, 0.018), 0.0090),
    ("toe3", (0.182, 0.020, 0.019), (0.240, 0.025, 0.016), 0.0085),
    ("toe4", (0.174, 0.031, 0.017), (0.228, 0.036, 0.015), 0.0080),
    ("toe5", (0.164, 0.040, 0.015), (0.212, 0.046, 0.013), 0.0075),
)
ANKLE = (0.060, -0.004, 0.075)  #: ankle joint centre (pitch/yaw/roll pivot), rig frame


def placement() -> tuple[np.ndarray, np.ndarray]:
    """The model's one rigid placement, template frame -> world: (R (3, 3), t (3,))."""
    R = rodrigues(np.array([0.0, 0.0, PLACE_YAW]))
    return R, R @ RIG_T + PLACE_SHIFT


def rig_in_world(side: str = "left") -> tuple[np.ndarray, np.ndarray]:
    """Rest joints (B, 3) and pose map (5, B, 3) of the rig in the world frame."""
    R = rodrigues(np.array([0.0, 0.0, PLACE_YAW]))
    return rest_joints() @ R.T + PLACE_SHIFT, pose_map(side) @ R.T

POSE_NAMES = ("pitch", "yaw", "roll", "toe_flex", "toe_abd")
#: anatomical ranges (radians) used for sampling poses
POSE_LIMITS = np.array([[-0.50, 0.35], [-0.35, 0.35], [-0.35, 0.25], [-0.30, 0.45], [-0.15, 0.25]])
BONE_NAMES = ("foot", "leg") + tuple(t[0] for t in TOES)
PARENTS = np.array([-1, 0, 0, 0, 0, 0, 0])
#: how much each toe turns (about +z) per radian of abduction
TOE_SPREAD = np.array([1.0, 0.3, -0.3, -0.7, -1.0])


def rest_joints() -> np.ndarray:
    """(B, 3) rest joint positions of the template, metres."""
    toes = [np.asarray(t[1]) for t in TOES]
    return np.stack([np.asarray(ANKLE), np.asarray(ANKLE)] + toes)


def pose_map(side: str = "left") -> np.ndarray:
    """(5, B, 3) axis-angle per bone per radian of each DoF, for a ``side`` foot (the signs
    below are written for a right foot; a left foot reflects them)."""
    pm = np.zeros((5, len(BONE_NAMES), 3))
    pm[0, 1] = (0.0, 1.0, 0.0)    # dorsiflexion: the shin tilts forward
    pm[1, 1] = (0.0, 0.0, -1.0)   # foot internal rotation = leg turns the other way
    pm[2, 1] = (-1.0, 0.0, 0.0)   # inversion = leg rolls the other way
    pm[3, 2:] = (0.0, -1.0, 0.0)  # extension lifts the toe tips
    pm[4, 2:, 2] = TOE_SPREAD
    return pm if side == "right" else reflect_axis_angles(pm)


def reflect_axis_angles(aa: np.ndarray) -> np.ndarray:
    """Axis-angles (..., 3) of the mirror image (y -> -y): a pseudovector becomes -M a."""
    return -np.asarray(aa) * np.array([1.0, -1.0, 1.0])


def _smoothstep(x: np.ndarray) -> np.ndarray:
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3 - 2 * x)


def skinning_weights(verts: np.ndarray) -> np.ndarray:
    """(V, B) smooth LBS weights for template vertices (V, 3); rows sum to 1."""
    x, y, z = verts.T
    leg = _smoothstep((z - 0.070) / 0.045) * _smoothstep((0.14 - x) / 0.03)
    toes = []
    for _, mtp, tip, radius in TOES:
        mtp, tip = np.asarray(mtp), np.asarray(tip)
        axis = (tip - mtp) / np.linalg.norm(tip - mtp)
        along = (verts - mtp) @ axis
        off = verts - mtp - along[:, None] * axis
        toes.append((along, np.linalg.norm(off[:, :2], axis=1)))
    dist = np.stack([d for _, d in toes], 1)
    member = np.exp(-(dist / 0.009) ** 2)
    member /= member.sum(1, keepdims=True) + 1e-12
    member = np.where(np.isfinite(member), member, 0.0)
    nearest = np.argmin(dist, axis=1)
    along = np.stack([a for a, _ in toes], 1)[np.arange(len(verts)), nearest]
    toe_w = member * _smoothstep((along + 0.012) / 0.026)[:, None]
    w = np.concatenate([np.zeros((len(verts), 1)), leg[:, None], toe_w], axis=1)
    w[:, 1:] *= np.minimum(1.0, 1.0 / np.maximum(w[:, 1:].sum(1, keepdims=True), 1e-12))
    w[:, 0] = 1.0 - w[:, 1:].sum(1)
    return w


def joint_regressor(verts: np.ndarray, joints: np.ndarray, radius: float = 0.02) -> np.ndarray:
    """(B, V) weights so that joint displacement = regressor @ vertex displacement."""
    d = np.linalg.norm(verts[None] - joints[:, None], axis=-1)
    w = np.exp(-(d / radius) ** 2)
    return w / w.sum(1, keepdims=True)


def rodrigues(aa: np.ndarray) -> np.ndarray:
    """Axis-angle (..., 3) -> rotation matrices (..., 3, 3)."""
    theta = np.linalg.norm(aa, axis=-1, keepdims=True)
    k = aa / np.maximum(theta, 1e-12)
    K = np.zeros(aa.shape[:-1] + (3, 3))
    K[..., 0, 1], K[..., 0, 2], K[..., 1, 2] = -k[..., 2], k[..., 1], -k[..., 0]
    K = K - np.swapaxes(K, -1, -2)
    th = theta[..., None]
    return np.eye(3) + np.sin(th) * K + (1 - np.cos(th)) * (K @ K)


def rotation_to_axis_angle(R: np.ndarray) -> np.ndarray:
    """(3, 3) rotation -> (3,) axis-angle (radians)."""
    angle = np.arccos(np.clip((np.trace(R) - 1) / 2, -1.0, 1.0))
    if angle < 1e-9:
        return np.zeros(3)
    axis = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    if np.linalg.norm(axis) < 1e-9:  # angle near pi
        w, V = np.linalg.eigh(R)
        axis = V[:, np.argmax(w)]
    return axis / np.linalg.norm(axis) * angle


def bone_transforms(joints: np.ndarray, z_p: np.ndarray, pmap: np.ndarray,
                    parents: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Global bone rotations (B, 3, 3) and translations (B, 3) for pose z_p (5,)."""
    local = rodrigues(np.einsum("d,dbk->bk", np.asarray(z_p, float), pmap))
    Rg = np.zeros_like(local)
    tg = np.zeros((len(joints), 3))
    for b, p in enumerate(parents):
        t_local = joints[b] - local[b] @ joints[b]
        if p < 0:
            Rg[b], tg[b] = local[b], t_local
        else:
            Rg[b], tg[b] = Rg[p] @ local[b], Rg[p] @ t_local + tg[p]
    return Rg, tg


def lbs(verts: np.ndarray, weights: np.ndarray, joints: np.ndarray, z_p: np.ndarray,
        pmap: np.ndarray, parents: np.ndarray) -> np.ndarray:
    """Linear blend skinning of verts (V, 3) with weights (V, B) at pose z_p (5,)."""
    Rg, tg = bone_transforms(joints, z_p, pmap, parents)
    per_bone = np.einsum("bij,vj->vbi", Rg, verts) + tg[None]
    return np.einsum("vb,vbi->vi", weights, per_bone)
