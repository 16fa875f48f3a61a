"""The 8 stand-in scans, and the baking of TOC and skinning onto any scan.

A scan arrives as a folder ``mesh.obj`` (+ ``mesh.mtl``) and a texture image, with its own
topology, in metres, world frame (sole on z = 0, long axis x), in a near-neutral pose.
Baking fits the foot model to it by surface distance (:mod:`foot.fit`) and transfers, per
scan vertex, the TOC and skinning weights of the fitted model's closest surface point. The
result, ``baked.npz``, also holds the skeleton in the scan's frame, so that
:func:`pose_scan` articulates the scan (pose angles are relative to the captured pose).

The stand-ins are generated from the model itself with known correspondence
(``truth.npz``), then remeshed, so the baking can be tested against the truth.
"""
from __future__ import annotations

import json
import os
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from . import skeleton as sk
from .fit import FitConfig, fit_to_surface
from .model import FootModel, side_sign
from .objfile import ObjMesh, read_obj, write_obj
from .skin import skin_texture
from .toc import SurfaceQuery

BAKED = "baked.npz"


@dataclass(frozen=True)
class StandInConfig:
    """How the stand-in scans are generated."""

    n_scans: int = 8
    seed: int = 7
    """Seed of all stand-in randomness (shapes, poses, textures)."""
    shape_scale: float = 1.2
    """Standard deviation of the sampled z_s."""
    pose_jitter: float = 0.05
    """Half-range of the near-neutral pose angles, radians."""
    edge_min: float = 0.0022
    edge_max: float = 0.0034
    """Target edge lengths (metres) of the remeshing: each scan gets its own topology."""
    texture_size: int = 1024


def scan_id(k: int) -> str:
    return f"scan_{k:02d}"


# ---- loading ------------------------------------------------------------------------------
@dataclass(frozen=True)
class Scan:
    """A scan folder's content: mesh with UVs, texture path, side ('right'/'left'/None)."""

    folder: Path
    mesh: ObjMesh
    texture: Path
    side: str | None


def load_scan(folder) -> Scan:
    """Load a scan folder; errors name the missing or broken file."""
    folder = Path(folder)
    if not folder.is_dir():
        raise FileNotFoundError(f"scan folder not found: {folder}")
    objs = sorted(folder.glob("*.obj"))
    if not objs:
        raise FileNotFoundError(f"{folder}: no .obj mesh in the scan folder")
    mesh = read_obj(objs[0])
    texture = Path(mesh.texture) if mesh.texture else _find_texture(folder)
    if texture is None or not texture.is_file():
        raise FileNotFoundError(f"{folder}: texture image not found ({texture or 'no map_Kd, no image'})")
    _check_image(texture)
    if mesh.uv is None:
        raise ValueError(f"{objs[0]}: the mesh has no texture coordinates (vt)")
    meta = folder / "meta.json"
    side = json.loads(meta.read_text()).get("side") if meta.is_file() else None
    return Scan(folder, mesh, texture, side)


def _find_texture(folder: Path) -> Path | None:
    for ext in ("png", "jpg", "jpeg"):
        found = sorted(folder.glob(f"*.{ext}"))
        if found:
            return found[0]
    return None


def _check_image(path: Path) -> None:
    from PIL import Image
    try:
        with Image.open(path) as im:
            im.verify()
    except Exception as e:
        raise ValueError(f"texture {path} is not a readable image: {e}") from None


# ---- baking -------------------------------------------------------------------------------
def skeleton_in_scan_frame(model: FootModel, fit) -> tuple[np.ndarray, np.ndarray]:
    """Joints (B, 3) and pose map (5, B, 3) of the fitted model in the scan's world frame."""
    joints = model.joints(fit.z_s)
    Rg, tg = sk.bone_transforms(joints, fit.z_p, model.pose_map, model.parents)
    posed = np.stack([joints[b] if p < 0 else Rg[p] @ joints[b] + tg[p]
                      for b, p in enumerate(model.parents)])
    M = np.diag([1.0, side_sign(fit.side), 1.0])
    R = sk.rodrigues(np.asarray(fit.r))
    # a reflection turns axis-angle (a pseudovector) into -M a
    pm = model.pose_map @ M.T * (1.0 if fit.side == "right" else -1.0)
    return fit.s * (posed @ M.T) @ R.T + fit.t, pm @ R.T


def bake(folder, model: FootModel, side: str | None = None, cfg: FitConfig = FitConfig()) -> dict:
    """Fit the model to the scan in ``folder`` and write ``baked.npz``; returns its content."""
    scan = load_scan(folder)
    side = side or scan.side
    sides = [side] if side in ("right", "left") else ["right", "left"]
    fits = [fit_to_surface(model, scan.mesh.verts, scan.mesh.faces, s, cfg) for s in sides]
    fit = min(fits, key=lambda f: f.rms)
    fv, ff = model.posed(fit.z_s, fit.z_p, fit.r, fit.s, fit.t, fit.side)
    face, bary, _, dist = SurfaceQuery(fv, ff).closest(scan.mesh.verts)
    corners = model.faces[face]
    toc = np.einsum("nk,nki->ni", bary, model.vertex_toc()[corners])
    weights = np.einsum("nk,nkb->nb", bary, model.weights[corners])
    joints, pmap = skeleton_in_scan_frame(model, fit)
    out = {"toc": toc, "weights": weights, "joints": joints, "parents": model.parents,
           "pose_map": pmap, "pose_limits": model.pose_limits,
           "bone_names": np.array(model.bone_names), "fit_json": np.array(json.dumps(fit.to_dict())),
           "surface_dist": dist, "model_digest": np.array(model.meta.get("digest", ""))}
    path = Path(folder) / BAKED
    tmp = path.with_name(f".baked.tmp{os.getpid()}.npz")
    np.savez_compressed(tmp, **out)
    os.replace(tmp, path)
    return out


def load_baked(folder) -> dict:
    """Read ``baked.npz`` of a scan folder (arrays; ``fit`` as a dict)."""
    path = Path(folder) / BAKED
    if not path.is_file():
        raise FileNotFoundError(f"{path}: scan not baked (run `python -m foot.scans bake {folder}`)")
    with np.load(path, allow_pickle=False) as z:
        out = {k: z[k] for k in z.files}
    out["fit"] = json.loads(str(out.pop("fit_json")))
    return out


def pose_scan(verts: np.ndarray, baked: dict, z_p) -> np.ndarray:
    """Articulate scan vertices (V, 3) by pose z_p (5,) relative to the captured pose (LBS)."""
    return sk.lbs(np.asarray(verts, float), baked["weights"], baked["joints"], np.asarray(z_p, float),
                  baked["pose_map"], baked["parents"])


# ---- the stand-ins ------------------------------------------------------------------------
def _remesh(verts: np.ndarray, faces: np.ndarray, edge: float) -> tuple[np.ndarray, np.ndarray]:
    import pymeshlab

    ms = pymeshlab.MeshSet()
    ms.add_mesh(pymeshlab.Mesh(vertex_matrix=verts, face_matrix=faces.astype(np.int32)))
    ms.meshing_isotropic_explicit_remeshing(targetlen=pymeshlab.PureValue(edge), iterations=6,
                                            maxsurfdist=pymeshlab.PureValue(edge / 10))
    m = ms.current_mesh()
    return np.asarray(m.vertex_matrix(), float), np.asarray(m.face_matrix(), np.int64)


#: texture cell (column, row) of each box-projection chart, on a 3 x 2 grid
_CHARTS = {(2, 1): (0, 0), (2, -1): (1, 0), (0, 1): (2, 0), (0, -1): (0, 1), (1, 1): (1, 1), (1, -1): (2, 1)}


def _box_uv(verts: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-corner UVs (3F, 2) by box projection: each face goes to the chart of its dominant
    normal axis (top, sole, front, back, medial, lateral), laid out on a 3 x 2 texture grid."""
    tri = verts[faces]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    axis = np.argmax(np.abs(n), axis=1)
    sign = np.sign(n[np.arange(len(n)), axis]).astype(int)
    lo, ext = verts.min(0), np.ptp(verts, axis=0).max()
    uv = np.zeros((len(faces), 3, 2))
    for (a, sg), (col, row) in _CHARTS.items():
        sel = (axis == a) & (sign == sg)
        other = [k for k in range(3) if k != a]
        local = (tri[sel][..., other] - lo[other]) / ext          # in [0, 1]
        uv[sel] = (np.array([col, row]) + 0.04 + 0.92 * local) / np.array([3.0, 2.0])
    return uv.reshape(-1, 2), np.arange(3 * len(faces)).reshape(-1, 3)


def _nail_points(model: FootModel) -> np.ndarray:
    """(5,) template vertex indices on top of each toe tip."""
    toe_w = model.weights[:, 2:]
    idx = []
    for k in range(toe_w.shape[1]):
        cand = np.flatnonzero(toe_w[:, k] > 0.9)
        score = model.verts[cand, 0] + 0.8 * model.verts[cand, 2]
        idx.append(cand[np.argmax(score)])
    return np.array(idx)


def make_standin(folder, k: int, model: FootModel, cfg: StandInConfig = StandInConfig()) -> None:
    """Generate stand-in scan ``k`` into ``folder`` (mesh.obj, texture.png, meta.json, truth.npz)."""
    rng = np.random.default_rng([cfg.seed, k])
    z_s = rng.standard_normal(model.n_shape) * cfg.shape_scale
    z_s[0] = np.linspace(-1.8, 1.8, cfg.n_scans)[(3 * k) % cfg.n_scans]
    z_p = rng.uniform(-cfg.pose_jitter, cfg.pose_jitter, 5)
    side = "right" if k % 2 == 0 else "left"
    r = np.array([0.0, 0.0, rng.uniform(-0.15, 0.15)])
    t = np.array([rng.uniform(-0.03, 0.03), rng.uniform(-0.03, 0.03), 0.0])
    mv, mf = model.posed(z_s, z_p, r, 1.0, t, side)
    edge = cfg.edge_min + (cfg.edge_max - cfg.edge_min) * k / max(cfg.n_scans - 1, 1)
    verts, faces = _remesh(mv, mf, edge)
    face, bary, _, _ = SurfaceQuery(mv, mf).closest(verts)
    toc_true = np.einsum("nk,nki->ni", bary, model.vertex_toc()[model.faces[face]])
    uv, face_uv = _box_uv(verts, faces)
    nails = SurfaceQuery(verts, faces).closest(mv[_nail_points(model)])[0]
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    skin_texture(rng, uv[face_uv[nails, 0]], cfg.texture_size).save(folder / "texture.png")
    write_obj(folder / "mesh.obj", ObjMesh(verts, faces, uv, face_uv, texture=str(folder / "texture.png")))
    np.savez_compressed(folder / "truth.npz", toc=toc_true, z_s=z_s, z_p=z_p, r=r, t=t)
    meta = {"id": scan_id(k), "side": side, "edge": edge, "generator": asdict(cfg),
            "model_digest": model.meta.get("digest", "")}
    (folder / "meta.json").write_text(json.dumps(meta, indent=1))


def standin_digest(model: FootModel, cfg: StandInConfig) -> str:
    """Hash of the model, the generator settings and the generating/baking code."""
    import hashlib

    h = hashlib.sha1(json.dumps([model.meta.get("digest", ""), asdict(cfg)], sort_keys=True).encode())
    for name in ("scans.py", "fit.py", "skin.py", "objfile.py", "toc.py"):
        h.update((Path(__file__).parent / name).read_bytes())
    return h.hexdigest()[:12]


def scan_complete(folder: Path) -> bool:
    return all((folder / n).is_file() for n in ("mesh.obj", "texture.png", "meta.json", BAKED))


def ensure_scans(cache_dir=None, model: FootModel | None = None,
                 cfg: StandInConfig = StandInConfig(), progress: bool = True,
                 ids=None) -> list[Path]:
    """The stand-in scan folders ``CACHE/scans/DIGEST/scan_0k``, generated and baked when missing.

    ``ids`` restricts the work (and the returned list) to some scan numbers.
    """
    from tqdm import tqdm

    from .model import default_cache_dir, default_model

    cache = Path(cache_dir) if cache_dir is not None else default_cache_dir()
    model = model or default_model(cache)
    root = cache / "scans" / standin_digest(model, cfg)
    ids = list(range(cfg.n_scans)) if ids is None else [int(k) for k in ids]
    bad = [k for k in ids if not 0 <= k < cfg.n_scans]
    if bad:
        raise ValueError(f"stand-in scan numbers must be in 0..{cfg.n_scans - 1}, got {bad}")
    folders = {k: root / scan_id(k) for k in ids}
    todo = [k for k in ids if not scan_complete(folders[k])]
    for k in tqdm(todo, desc="stand-in scans", disable=not progress or not todo):
        tmp = root / f".{scan_id(k)}.tmp{os.getpid()}"
        make_standin(tmp, k, model, cfg)
        bake(tmp, model)
        if folders[k].exists():
            import shutil
            shutil.rmtree(folders[k])
        os.replace(tmp, folders[k])
    return [folders[k] for k in ids]
