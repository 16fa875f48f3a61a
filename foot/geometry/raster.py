"""CPU reference renderer of label maps (mask, TOC, normal, depth, face id) by ray casting.

One ray per pixel centre (j + 0.5, i + 0.5) from :meth:`foot.geometry.camera.Camera.rays`; the first
hit is found with trimesh's ray engine (Embree through ``embreex`` when installed, else
trimesh's pure-numpy engine, which is far slower), then intersected again exactly in
float64 against the triangle it reported (Moller-Trumbore), so depth and barycentrics do
not carry Embree's float32 error. Values are interpolated barycentrically without any
filtering, so silhouette pixels hold pure foot values (like a 1-spp label pass).

Normals follow Cycles' smooth shading: barycentric interpolation of per-vertex normals
(corner-angle weighted by default, as Blender computes them), renormalised, expressed in
the OpenCV camera frame, and flipped together with the geometric normal when the hit
triangle is seen from its back, so they face the camera (negative dot with the view ray,
hence z < 0 for surfaces in front of the camera's principal axis).
"""
from __future__ import annotations

import numpy as np
import trimesh

from foot.geometry.camera import Camera
from foot.geometry.mesh import check_mesh, vertex_normals as _vertex_normals

try:  # Embree is an optional speed-up; the numpy engine gives the same hits, slowly.
    from trimesh.ray.ray_pyembree import RayMeshIntersector as _Intersector
except ImportError:  # pragma: no cover - depends on the environment
    from trimesh.ray.ray_triangle import RayMeshIntersector as _Intersector

LABEL_KEYS = ("mask", "toc", "normal", "depth", "face")


def render_labels(verts, faces, vertex_toc, camera: Camera, vertex_normals=None,
                  floor: bool = False, floor_z: float = 0.0) -> dict:
    """Ray-cast exact per-pixel labels of a mesh seen by ``camera``.

    Args:
        verts: (V, 3) world-frame vertices, metres.
        faces: (F, 3) vertex indices.
        vertex_toc: (V, 3) per-vertex TOC (any per-vertex 3-vector is interpolated alike).
        camera: the view (OpenCV, world-to-camera).
        vertex_normals: optional (V, 3) world-frame vertex normals; default: corner-angle
            weighted normals of the mesh (Blender's smooth shading).
        floor: if True the plane Z = ``floor_z`` occludes the mesh where it is hit first
            (the floor itself adds nothing to the labels).

    Returns:
        dict with ``mask (H, W) float32`` 0/1, ``toc (H, W, 3) float32`` (0 off the foot),
        ``normal (H, W, 3) float32`` unit, OpenCV camera frame, facing the camera (0 off),
        ``depth (H, W) float32`` planar +Z metres (0 off), ``face (H, W) int32`` (-1 off).
    """
    if not isinstance(camera, Camera):
        raise ValueError(f"camera must be a foot.geometry.camera.Camera, got {type(camera).__name__}")
    scene = LabelScene(verts, faces, vertex_toc, floor_z=floor_z if floor else None,
                       vertex_normals=vertex_normals)
    return scene.labels(camera)


def _intersect_triangles(tri: np.ndarray, o: np.ndarray,
                         d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Moller-Trumbore for paired rays and triangles ``tri (M, 3, 3)``: ``(t (M,), bary (M, 3))``."""
    e1, e2 = tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
    p = np.cross(d, e2)
    det = np.sum(e1 * p, axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / det
        s = o - tri[:, 0]
        u = np.sum(s * p, axis=1) * inv
        q = np.cross(s, e1)
        w = np.sum(d * q, axis=1) * inv
        t = np.sum(e2 * q, axis=1) * inv
    bary = np.clip(np.stack([1.0 - u - w, u, w], axis=1), 0.0, None)
    total = bary.sum(axis=1, keepdims=True)
    bary = np.divide(bary, total, out=np.full_like(bary, 1.0 / 3.0), where=total > 0)
    return t, bary


def _shading_normals(v, f, vn, tri_idx, bary, dirs) -> np.ndarray:
    """(M, 3) world-frame unit smooth normals, flipped where the triangle is back-facing."""
    n = np.einsum("nk,nkd->nd", bary, vn[f[tri_idx]])
    tri = v[f[tri_idx]]
    geo = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    back = np.sum(geo * dirs, axis=1) > 0
    n[back] *= -1.0
    length = np.linalg.norm(n, axis=1, keepdims=True)
    fallback = geo * np.where(back, -1.0, 1.0)[:, None]  # zero interpolated normal: use the face's
    n = np.where(length > 1e-12, n, fallback)
    return n / np.linalg.norm(n, axis=1, keepdims=True)


def _in_front_of_floor(o: np.ndarray, d: np.ndarray, t: np.ndarray, floor_z: float) -> np.ndarray:
    """(M,) bool: the mesh hit comes before the ray meets the floor plane Z = floor_z."""
    with np.errstate(divide="ignore", invalid="ignore"):
        t_floor = (floor_z - o[:, 2]) / d[:, 2]
    blocked = (o[:, 2] > floor_z) & (d[:, 2] < 0) & (t_floor < t)
    return ~blocked


def _assemble(camera: Camera, ray_idx, tri_idx, toc, normal, depth) -> dict:
    h, w = camera.height, camera.width
    mask = np.zeros(h * w, np.float32)
    mask[ray_idx] = 1.0
    face = np.full(h * w, -1, np.int32)
    face[ray_idx] = tri_idx
    out = {"mask": mask.reshape(h, w), "face": face.reshape(h, w)}
    for key, val in (("toc", toc), ("normal", normal), ("depth", depth)):
        full = np.zeros((h * w,) + val.shape[1:], np.float32)
        full[ray_idx] = val
        out[key] = full.reshape((h, w) + val.shape[1:])
    return out


def _check_inputs(verts, faces, vertex_toc, vertex_normals):
    v, f = check_mesh(verts, faces, name="render_labels mesh")
    toc = np.asarray(vertex_toc, dtype=np.float64)
    if toc.shape != v.shape:
        raise ValueError(f"render_labels: vertex_toc must have shape {v.shape} (one TOC per "
                         f"vertex), got {toc.shape}")
    if not np.all(np.isfinite(toc)):
        raise ValueError("render_labels: vertex_toc contains NaN or inf")
    if vertex_normals is None:
        vn = _vertex_normals(v, f)
    else:
        vn = np.asarray(vertex_normals, dtype=np.float64)
        if vn.shape != v.shape or not np.all(np.isfinite(vn)):
            raise ValueError(f"render_labels: vertex_normals must be finite with shape "
                             f"{v.shape}, got {vn.shape}")
    return v, f, toc, vn


class LabelScene:
    """Labels of one posed foot among occluders, for many cameras (one BVH, one set of normals).

    Args:
        verts, faces: (V, 3) world-frame vertices (metres) and (F, 3) faces of the foot.
        vertex_toc: (V, 3) per-vertex TOC of the foot.
        occluders: list of (V_k, 3), (F_k, 3) world-frame meshes that hide the foot where they
            are hit first (a leg, clutter); they carry no label.
        floor_z: the plane Z = floor_z occludes too (None: no floor).
        vertex_normals: optional (V, 3) foot vertex normals (default: corner-angle weighted).
        sheet: optional (4, 3) world corners (metres, in order round the quad) of a sheet of
            paper under the foot: it occludes like the others, and :meth:`labels` adds its own
            map ``paper``, 1 where the sheet is the first surface hit (0 everywhere without one).
    """

    def __init__(self, verts, faces, vertex_toc, occluders=(), floor_z: float | None = 0.0,
                 vertex_normals=None, sheet=None):
        v, f, toc, vn = _check_inputs(verts, faces, vertex_toc, vertex_normals)
        quad = [] if sheet is None else [_sheet_quad(sheet, "LabelScene")]
        self.verts, self.faces = _joined([(v, f), *occluders, *quad])
        n = len(self.verts)
        # the sheet's face range in the joined mesh, its last two faces (none: empty)
        self.sheet_faces = (len(self.faces) - 2, len(self.faces)) if quad else (0, 0)
        self.n_foot_faces = len(f)
        self.toc = np.concatenate([toc, np.zeros((n - len(v), 3))])
        self.normals = np.concatenate([vn, np.zeros((n - len(v), 3))])
        self.floor_z = floor_z
        self._intersector = _Intersector(trimesh.Trimesh(self.verts, self.faces, process=False, validate=False))

    def labels(self, camera) -> dict:
        """``render_labels``' maps of ``camera`` (a Camera or its dict) for the foot only:
        pixels whose first hit is an occluder (or the floor) are 0 everywhere, face -1; plus
        ``paper`` (H, W) float32, 1 where the sheet is the first hit (all 0 without a sheet)."""
        cam = camera if isinstance(camera, Camera) else Camera.from_dict(camera)
        origins, dirs = cam.rays()
        tri, ray = self._intersector.intersects_id(origins, dirs, multiple_hits=False)
        order = np.argsort(ray, kind="stable")
        tri, ray = np.asarray(tri, np.int64)[order], np.asarray(ray, np.int64)[order]
        t, bary = _intersect_triangles(self.verts[self.faces[tri]], origins[ray], dirs[ray])
        front = np.isfinite(t) & (t > 0)
        if self.floor_z is not None:
            front &= _in_front_of_floor(origins[ray], dirs[ray], t, self.floor_z)
        paper = np.zeros(cam.height * cam.width, np.float32)
        lo, hi = self.sheet_faces
        paper[ray[front & (tri >= lo) & (tri < hi)]] = 1.0
        keep = front & (tri < self.n_foot_faces)
        ray, tri, t, bary = ray[keep], tri[keep], t[keep], bary[keep]
        f = self.faces
        normal = _shading_normals(self.verts, f, self.normals, tri, bary, dirs[ray]) @ cam.R.T
        hit = origins[ray] + t[:, None] * dirs[ray]
        out = _assemble(cam, ray, tri, toc=np.einsum("nk,nkd->nd", bary, self.toc[f[tri]]),
                        normal=normal, depth=cam.world_to_camera(hit)[:, 2])
        out["paper"] = paper.reshape(cam.height, cam.width)
        return out


def _sheet_quad(sheet, who: str) -> tuple[np.ndarray, np.ndarray]:
    """The sheet's (4, 3) corners (metres, in order round the quad) as a two-triangle mesh
    ``(verts (4, 3), faces (2, 3))``; ValueError naming ``who`` for anything else."""
    corners = np.asarray(sheet, np.float64)
    if corners.shape != (4, 3) or not np.all(np.isfinite(corners)):
        raise ValueError(f"{who}: sheet must be (4, 3) finite corners, got {corners.shape}")
    return corners, np.array([[0, 1, 2], [0, 2, 3]], np.int64)


def _joined(meshes) -> tuple[np.ndarray, np.ndarray]:
    """One mesh ``(verts (V, 3) float64, faces (F, 3) int64)`` of ``(verts, faces)`` pairs, in
    order: each part's faces index its own vertices, shifted past the parts before it."""
    parts_v, parts_f, n = [], [], 0
    for v, f in meshes:
        parts_v.append(np.asarray(v, np.float64))
        parts_f.append(np.asarray(f, np.int64) + n)
        n += len(v)
    return np.concatenate(parts_v), np.concatenate(parts_f)


def sheet_seen(camera, sheet, occluders=()) -> np.ndarray:
    """(H, W) float32 of ``camera`` (a Camera or its dict): 1 where the sheet (``sheet``: (4, 3)
    world corners, metres, in order round the quad) is the first surface a pixel's ray meets
    among it and the ``occluders`` ((V_k, 3), (F_k, 3) world meshes, metres), else 0. The
    foot is no occluder here: take its label mask away (the relabelling of shards rendered
    before :class:`LabelScene` labelled the paper)."""
    verts, faces = _joined([*occluders, _sheet_quad(sheet, "sheet_seen")])
    first = len(faces) - 2  # the sheet's two faces come last
    mesh = trimesh.Trimesh(verts, faces, process=False, validate=False)
    cam = camera if isinstance(camera, Camera) else Camera.from_dict(camera)
    origins, dirs = cam.rays()
    tri, ray = _Intersector(mesh).intersects_id(origins, dirs, multiple_hits=False)
    seen = np.zeros(cam.height * cam.width, np.float32)
    seen[np.asarray(ray, np.int64)[np.asarray(tri, np.int64) >= first]] = 1.0
    return seen.reshape(cam.height, cam.width)
