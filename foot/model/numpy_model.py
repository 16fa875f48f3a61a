"""The foot model: FIND (the batched F and the fits' evaluator are in :mod:`foot.model.batched`).

``F(x1, z_s, z_p, r, s, t) = s Rot(r) mirror(place(x1 + disp(x1; z_s, z_p))) + t`` for points
x1 on FIND's template surface (the template's own frame, metres), where

* ``disp`` is FIND's field (:mod:`foot.model.find`), z_s and z_p its 100-d shape and pose latents;
* ``place`` is the one rigid transform from the template frame to the world frame
  (:attr:`FootModel.place_R`, :attr:`FootModel.place_t`, from :func:`foot.model.skeleton.placement`):
  the template frame is already Z up, so it is a turn about Z (11.5 deg, which puts the mean
  foot's footprint axis on X) and a shift (heel at X = 0, sole on Z = 0);
* ``mirror`` flips world y for the other footedness. FIND's template is a **left** foot (its
  medial side is -y); a right foot is its mirror image and keeps the TOC of the mirrored point.

TOC is the template's own bounding box in ``template.obj`` coordinates (no axis flipped), as
FIND and FOCUS define it, so TOCs are comparable with other FIND users'.
The vendored files (``foot/data/find``, MIT, Copyright (c) 2022 Ollie Boyne) are FIND's
web-demo export (github OllieBoyne/FIND, docs/find-demo-model).
"""
from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import numpy as np

from foot.model import skeleton as sk
from foot.model.find import LATENT_DIM, FindField
from foot.geometry.mesh import subdivide_midpoint
from foot.geometry.toc import SurfaceQuery
from foot.io.objfile import read_obj

MODEL_DIR = Path(__file__).resolve().parents[1] / "data" / "find"
MODEL_FILES = ("template.obj", "model.onnx", "latents.json")
#: FIND's template is a left foot (medial side at -y); the other side is mirrored
NATIVE_SIDE = "left"
#: default subdivision level of meshes made from the model (2000 -> 32,000 faces)
MESH_LEVEL = 2


@dataclass(frozen=True)
class LatentPrior:
    """A FIND latent's prior: ``mean`` (L,), principal directions ``dirs`` (3, L) orthonormal
    with ``std`` (3,) along them, and a weak isotropic ``iso_std`` elsewhere."""

    mean: np.ndarray
    dirs: np.ndarray
    std: np.ndarray
    iso_std: float = 0.05

    def latent(self, c=None) -> np.ndarray:
        """(L,) latent at coefficients c (3,) in units of std along the directions."""
        c = np.zeros(len(self.std)) if c is None else np.asarray(c, float).reshape(-1)
        if c.shape != self.std.shape:
            raise ValueError(f"latent coefficients must be {self.std.shape[0]} numbers, got {c.shape}")
        return self.mean + (c * self.std) @ self.dirs

    def whitening(self) -> np.ndarray:
        """(3 + L, L) W with ``||W (z - mean)||^2`` the prior's squared Mahalanobis distance."""
        along = self.dirs / self.std[:, None]
        rest = (np.eye(self.dirs.shape[1]) - self.dirs.T @ self.dirs) / self.iso_std
        return np.concatenate([along, rest])


@dataclass(frozen=True)
class FootModel:
    """FIND and everything the project adds to it (see module doc).

    Attributes:
        verts: (V, 3) template vertices, template frame, metres (FIND's ``template.obj``).
        faces: (F, 3) outward-wound triangles of the template.
        field: FIND's field (:class:`foot.model.find.FindField`, float32 weights).
        shape, pose, tex: the latent priors.
        place_R, place_t: template frame -> world frame (rigid), ``x_w = place_R x + place_t``.
        toc_lo, toc_hi: (3,) the TOC box: the template's bounding box, template frame.
        weights: (V, B) skinning weights of the 5-DoF rig on the template.
        joints_rest: (B, 3) rig joints, world frame, template shape and mean latents, native side.
        parents, pose_map (5, B, 3), pose_limits (5, 2), bone_names, pose_names: the rig
            (:mod:`foot.model.skeleton`), native side.
        digest: hash of the model files and the rig code.
    """

    verts: np.ndarray
    faces: np.ndarray
    field: FindField
    shape: LatentPrior
    pose: LatentPrior
    tex: LatentPrior
    place_R: np.ndarray
    place_t: np.ndarray
    toc_lo: np.ndarray
    toc_hi: np.ndarray
    weights: np.ndarray
    joints_rest: np.ndarray
    parents: np.ndarray
    pose_map: np.ndarray
    pose_limits: np.ndarray
    digest: str
    bone_names: tuple = sk.BONE_NAMES
    pose_names: tuple = sk.POSE_NAMES
    native_side: str = NATIVE_SIDE
    _dense: dict = field(default_factory=dict, compare=False, repr=False)

    @property
    def meta(self) -> dict:
        return {"digest": self.digest, "model": "FIND", "native_side": self.native_side}

    # ---- frames and TOC -------------------------------------------------------------------
    def to_world(self, p: np.ndarray) -> np.ndarray:
        """(N, 3) template-frame points -> world frame (the one rigid placement)."""
        return np.asarray(p, float) @ self.place_R.T + self.place_t

    def vertex_toc(self) -> np.ndarray:
        """(V, 3) TOC of the template vertices."""
        return self.toc(self.verts)

    def toc(self, p: np.ndarray) -> np.ndarray:
        """(N, 3) template-frame points -> TOC."""
        return (np.asarray(p, float) - self.toc_lo) / (self.toc_hi - self.toc_lo)

    def mirror_sign(self, side: str) -> float:
        """+1 for the template's own footedness, -1 for the mirrored one."""
        if side not in ("right", "left"):
            raise ValueError(f"side must be 'right' or 'left', got {side!r}")
        return 1.0 if side == self.native_side else -1.0

    # ---- dense surface --------------------------------------------------------------------
    def surface(self, level: int = MESH_LEVEL) -> tuple[np.ndarray, np.ndarray]:
        """The template surface subdivided ``level`` times (flat midpoint subdivision, so every
        vertex lies on the template): (verts (V', 3) template frame, faces (4^level F, 3))."""
        if level not in self._dense:
            v, f = self.verts, self.faces
            for _ in range(int(level)):
                v, f = subdivide_midpoint(v, f)
            self._dense[level] = (v, f)
        return self._dense[level]

    def surface_toc(self, level: int = MESH_LEVEL) -> np.ndarray:
        """(V', 3) TOC of :meth:`surface` vertices (exact: they lie on the template)."""
        return self.toc(self.surface(level)[0])

    def surface_weights(self, level: int = MESH_LEVEL) -> np.ndarray:
        """(V', B) skinning weights of :meth:`surface` vertices (interpolated on the template)."""
        key = ("weights", level)
        if key not in self._dense:
            face, bary, _, _ = SurfaceQuery(self.verts, self.faces).closest(self.surface(level)[0])
            self._dense[key] = np.einsum("nk,nkb->nb", bary, self.weights[self.faces[face]])
        return self._dense[key]

    # ---- evaluation -----------------------------------------------------------------------
    def latents(self, z_s=None, z_p=None) -> tuple[np.ndarray, np.ndarray]:
        """Full latents; None -> the prior mean. Errors name the bad one."""
        return _latent(z_s, self.shape, "z_s"), _latent(z_p, self.pose, "z_p")

    def deform(self, points: np.ndarray, z_s=None, z_p=None) -> np.ndarray:
        """(N, 3) template points -> world points of the native side, rest placement."""
        return self._deformed(points, self.field.encode(points), z_s, z_p)

    def _deformed(self, points: np.ndarray, features: np.ndarray, z_s, z_p) -> np.ndarray:
        """:meth:`deform` of ``points`` whose encoding ``features`` (N, 256) is at hand."""
        zs, zp = self.latents(z_s, z_p)
        return self.to_world(np.asarray(points, float) + self.field.displacement(features, zs, zp))

    def colours(self, points: np.ndarray, z_t=None) -> np.ndarray:
        """(N, 3) template points -> FIND's colour head, RGB in (0, 1)."""
        zt = _latent(z_t, self.tex, "z_t")
        return self.field.colour(self.field.encode(points), zt).astype(np.float64)

    def place(self, x: np.ndarray, r=None, s: float = 1.0, t=None, side: str = "right") -> np.ndarray:
        """Native-side world points (N, 3) -> ``s Rot(r) mirror(x) + t``."""
        x = np.asarray(x, float) * np.array([1.0, self.mirror_sign(side), 1.0])
        R = sk.rodrigues(_vec(r, 3, "r"))
        return float(s) * x @ R.T + _vec(t, 3, "t")

    def posed(self, z_s=None, z_p=None, r=None, s: float = 1.0, t=None, side: str = "right",
              level: int = MESH_LEVEL) -> tuple[np.ndarray, np.ndarray]:
        """(verts (V', 3), faces (F', 3)) of the model on :meth:`surface` ``level``, world frame,
        outward winding for either side."""
        moved = self._deformed(self.surface(level)[0], self.surface_features(level), z_s, z_p)
        return self.place(moved, r, s, t, side), self.surface_faces(level, side)

    def surface_features(self, level: int = MESH_LEVEL) -> np.ndarray:
        """(V', 256) FIND's latent-free features of the :meth:`surface` vertices (its
        encoding, the costly half of a forward pass), computed once per model."""
        key = ("features", level)
        if key not in self._dense:
            self._dense[key] = self.field.encode(self.surface(level)[0])
        return self._dense[key]

    def surface_faces(self, level: int = MESH_LEVEL, side: str = "left") -> np.ndarray:
        """(F', 3) faces of :meth:`surface` wound outwards for a ``side`` foot (the mirrored side
        reverses the corner order: barycentric coordinates on them follow that order)."""
        f = self.surface(level)[1]
        return f if self.mirror_sign(side) > 0 else f[:, ::-1].copy()

    def joints(self, z_s=None, z_p=None) -> np.ndarray:
        """(B, 3) rig joints of a shape, world frame, native side: the rest joints moved by the
        regressed displacement of the template vertices around them."""
        rest = self.to_world(self.verts)
        moved = self.deform(self.verts, z_s, z_p) - rest
        return self.joints_rest + sk.joint_regressor(rest, self.joints_rest) @ moved


def _vec(x, n: int, name: str) -> np.ndarray:
    if x is None:
        return np.zeros(n)
    x = np.asarray(x, dtype=np.float64).reshape(-1)
    if x.shape != (n,) or not np.all(np.isfinite(x)):
        raise ValueError(f"{name} must be {n} finite numbers, got shape {x.shape}")
    return x


def _latent(z, prior: LatentPrior, name: str) -> np.ndarray:
    return prior.mean.copy() if z is None else _vec(z, LATENT_DIM, name)


def _prior(d: dict, name: str, path: Path) -> LatentPrior:
    try:
        mean, dirs, std = (np.asarray(d[name][k], np.float64) for k in ("mean", "V", "stddev"))
    except KeyError as e:
        raise ValueError(f"{path}: latent {name!r} lacks {e}") from None
    if mean.shape != (LATENT_DIM,) or dirs.shape != (3, LATENT_DIM) or std.shape != (3,):
        raise ValueError(f"{path}: latent {name!r} has shapes {mean.shape}, {dirs.shape}, {std.shape}")
    if not np.allclose(dirs @ dirs.T, np.eye(3), atol=1e-4):
        raise ValueError(f"{path}: the directions of latent {name!r} are not orthonormal")
    return LatentPrior(mean, dirs, std)


def model_digest(folder: Path) -> str:
    """Hash of the model files and of the rig code (a change re-bakes cached scans)."""
    h = hashlib.sha1()
    for name in MODEL_FILES:
        h.update((folder / name).read_bytes())
    h.update((Path(__file__).parent / "skeleton.py").read_bytes())
    return h.hexdigest()[:12]


def load_model(folder=MODEL_DIR) -> FootModel:
    """Read a FIND export folder (``template.obj``, ``model.onnx``, ``latents.json``)."""
    folder = Path(folder)
    missing = [n for n in MODEL_FILES if not (folder / n).is_file()]
    if missing:
        raise FileNotFoundError(f"{folder}: FIND model files missing: {', '.join(missing)}")
    obj = read_obj(folder / "template.obj")
    verts, faces = np.asarray(obj.verts, np.float64), np.asarray(obj.faces, np.int64)
    lat_path = folder / "latents.json"
    try:
        lat = json.loads(lat_path.read_text())
    except json.JSONDecodeError as e:
        raise ValueError(f"{lat_path}: not JSON ({e})") from None
    priors = {k: _prior(lat, k, lat_path) for k in ("shape", "pose", "tex")}
    field_ = FindField.from_onnx(folder / "model.onnx")
    place_R, place_t = sk.placement()
    joints, pmap = sk.rig_in_world(NATIVE_SIDE)
    return FootModel(verts=verts, faces=faces, field=field_, **priors, place_R=place_R, place_t=place_t,
                     toc_lo=verts.min(0), toc_hi=verts.max(0), weights=sk.skinning_weights(verts + sk.RIG_T),
                     joints_rest=joints, parents=sk.PARENTS.copy(), pose_map=pmap,
                     pose_limits=sk.POSE_LIMITS.copy(), digest=model_digest(folder))


@lru_cache(maxsize=2)
def _cached(folder: str) -> FootModel:
    return load_model(folder)


def default_model() -> FootModel:
    """The vendored FIND model (loaded once per process)."""
    return _cached(str(MODEL_DIR))
