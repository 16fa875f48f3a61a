"""The 8 stand-in scans, and the baking of TOC and skinning onto any scan.

A scan arrives as a folder ``mesh.obj`` (+ ``mesh.mtl``) and a texture image, with its own
topology, in metres, world frame (sole on z = 0, long axis x), in a near-neutral pose.
Baking fits the foot model to it by surface distance (:mod:`foot.model.fit`) and transfers, per
scan vertex, the TOC and skinning weights of the fitted model's closest surface point. The
result, ``baked.npz``, also holds the skeleton in the scan's frame, so that
:func:`pose_scan` articulates the scan (pose angles are relative to the captured pose).

The stand-ins are 8 FIND feet (shape and texture latents spread over FIND's published
directions, a range of sizes, both footednesses), each made as a scan would arrive: the field
evaluated on the subdivided template (32,000 faces), remeshed to its own topology, box-projected
UVs and a texture whose base colour is FIND's colour head, with procedural detail. Their
correspondence is known (``truth.npz``), so the baking can be tested against it.
"""
from __future__ import annotations

import hashlib
import json
import os
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
from PIL import Image
from scipy.interpolate import LinearNDInterpolator, NearestNDInterpolator
from tqdm import tqdm

from foot.model import skeleton as sk
from foot.model.fit import FitConfig, fit_to_surface
from foot.model.numpy_model import FootModel, default_model
from foot.io.objfile import ObjMesh, read_obj, write_obj
from foot.standins.skin import SKIN_TONES, skin_texture
from foot.geometry.toc import SurfaceQuery
from foot.io.atomic import atomic_path, check_writable, replace_folder
from foot.resources import default_cache_dir

BAKED = "baked.npz"


@dataclass(frozen=True)
class StandInConfig:
    """How the stand-in scans are generated."""

    n_scans: int = 8
    seed: int = 7
    """Seed of all stand-in randomness (shapes, poses, textures)."""
    coef_range: float = 2.0
    """Shape and texture coefficients lie within +-this many std along FIND's directions."""
    pose_range: float = 0.6
    """Pose-latent coefficients lie within +-this many std (near-neutral captured poses)."""
    scale_range: tuple = (0.92, 1.08)
    """Overall scale factors s, spread evenly over the scans (foot lengths about 240-285 mm)."""
    level: int = 2
    """Subdivision level of the template the field is evaluated on (2: 32,000 faces)."""
    edge_min: float = 0.0020
    edge_max: float = 0.0030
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
    try:
        with Image.open(path) as im:
            im.verify()
    except Exception as e:
        raise ValueError(f"texture {path} is not a readable image: {e}") from None


# ---- baking -------------------------------------------------------------------------------
def skeleton_in_scan_frame(model: FootModel, fit) -> tuple[np.ndarray, np.ndarray]:
    """Joints (B, 3) and pose map (5, B, 3) of the fitted model in the scan's world frame."""
    sign = model.mirror_sign(fit.side)
    joints = model.place(model.joints(fit.z_s, fit.z_p), fit.r, fit.s, fit.t, fit.side)
    pm = model.pose_map if sign > 0 else sk.reflect_axis_angles(model.pose_map)
    return joints, pm @ sk.rodrigues(np.asarray(fit.r)).T


def closest_corners(mesh: tuple[np.ndarray, np.ndarray], points: np.ndarray
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For points (N, 3): the closest point of a mesh posed from the model (``model.posed``: its
    vertices are the subdivided template's, in that order, and its faces carry the winding of
    the side), as (corner vertex indices (N, 3), barycentric (N, 3), distance (N,))."""
    face, bary, _, dist = SurfaceQuery(*mesh).closest(points)
    return mesh[1][face], bary, dist


def transfer(model: FootModel, fit, verts: np.ndarray, level: int) -> dict:
    """TOC, skinning weights and distance of each point (N, 3) from the closest point of the
    fitted model surface (subdivision ``level``)."""
    corners, bary, dist = closest_corners(fit.mesh(model, level), verts)
    toc = model.toc(np.einsum("nk,nki->ni", bary, model.surface(level)[0][corners]))
    weights = np.einsum("nk,nkb->nb", bary, model.surface_weights(level)[corners])
    return {"toc": toc, "weights": weights, "surface_dist": dist}


def bake(folder, model: FootModel, side: str | None = None, cfg: FitConfig = FitConfig()) -> dict:
    """Fit FIND to the scan in ``folder`` and write ``baked.npz``; returns its content."""
    scan = load_scan(folder)
    side = side or scan.side
    sides = [side] if side in ("right", "left") else ["right", "left"]
    fits = [fit_to_surface(model, scan.mesh.verts, scan.mesh.faces, s, cfg) for s in sides]
    fit = min(fits, key=lambda f: f.losses["rms_mm"])
    out = transfer(model, fit, scan.mesh.verts, cfg.level)
    joints, pmap = skeleton_in_scan_frame(model, fit)
    out.update({"joints": joints, "parents": model.parents, "pose_map": pmap, "pose_limits": model.pose_limits,
                "bone_names": np.array(model.bone_names),
                "fit_json": np.array(json.dumps({**fit.to_dict(), "config": asdict(cfg)})),
                "model_digest": np.array(model.digest)})
    with atomic_path(Path(folder) / BAKED, ".npz") as tmp:
        np.savez_compressed(tmp, **out)
    return out


def load_baked(folder) -> dict:
    """Read ``baked.npz`` of a scan folder (arrays; ``fit`` as a dict)."""
    path = Path(folder) / BAKED
    if not path.is_file():
        raise FileNotFoundError(f"{path}: scan not baked (run `python -m foot bake folder={folder}`)")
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
    import pymeshlab  # noqa: PLC0415  (after bpy in a rendering process: both bundle Embree; heavy)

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
    world = model.to_world(model.verts)
    idx = []
    for k in range(toe_w.shape[1]):
        cand = np.flatnonzero(toe_w[:, k] >= 0.8 * toe_w[:, k].max())
        score = world[cand, 0] + 0.8 * world[cand, 2]
        idx.append(cand[np.argmax(score)])
    return np.array(idx)


def standin_params(k: int, cfg: StandInConfig = StandInConfig()) -> dict:
    """FIND parameters of stand-in ``k``: latents, scale, side, placement (deterministic)."""
    rng = np.random.default_rng([cfg.seed, k])
    # a Latin-hypercube-like spread: every scan has a distinct level on each shape direction
    levels = np.linspace(-cfg.coef_range, cfg.coef_range, cfg.n_scans)
    c_s = np.array([levels[(k * m + j) % cfg.n_scans] for j, m in enumerate((1, 3, 5))])
    c_t = rng.uniform(-cfg.coef_range, cfg.coef_range, 3)
    c_p = rng.uniform(-cfg.pose_range, cfg.pose_range, 3)
    scales = np.linspace(*cfg.scale_range, cfg.n_scans)
    return {"c_shape": c_s, "c_pose": c_p, "c_tex": c_t, "s": float(scales[(5 * k + 2) % cfg.n_scans]),
            "side": "right" if k % 2 == 0 else "left", "r": np.array([0.0, 0.0, rng.uniform(-0.15, 0.15)]),
            "t_xy": rng.uniform(-0.03, 0.03, 2), "tone": int(k % len(SKIN_TONES))}


def make_standin(folder, k: int, model: FootModel, cfg: StandInConfig = StandInConfig()) -> None:
    """Generate stand-in scan ``k`` into ``folder`` (mesh.obj, texture.png, meta.json, truth.npz)."""
    rng = np.random.default_rng([cfg.seed, k, 1])
    p = standin_params(k, cfg)
    z_s, z_p, z_t = model.shape.latent(p["c_shape"]), model.pose.latent(p["c_pose"]), model.tex.latent(p["c_tex"])
    mv, mf = model.posed(z_s, z_p, p["r"], p["s"], [*p["t_xy"], 0.0], p["side"], level=cfg.level)
    t = np.array([*p["t_xy"], -mv[:, 2].min()])
    mv[:, 2] += t[2]
    edge = cfg.edge_min + (cfg.edge_max - cfg.edge_min) * ((3 * k) % cfg.n_scans) / max(cfg.n_scans - 1, 1)
    verts, faces = _remesh(mv, mf, edge)
    corners, bary, _ = closest_corners((mv, mf), verts)
    tmpl = np.einsum("nk,nki->ni", bary, model.surface(cfg.level)[0][corners])
    uv, face_uv = _box_uv(verts, faces)
    nail_world = model.place(model.deform(model.verts[_nail_points(model)], z_s, z_p), p["r"], p["s"], t, p["side"])
    nails = SurfaceQuery(verts, faces).closest(nail_world)[0]
    base = find_albedo(model.colours(tmpl, z_t), uv, face_uv, faces, cfg.texture_size, SKIN_TONES[p["tone"]])
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    skin_texture(rng, uv[face_uv[nails, 0]], cfg.texture_size, base=base).save(folder / "texture.png")
    write_obj(folder / "mesh.obj", ObjMesh(verts, faces, uv, face_uv, texture=str(folder / "texture.png")))
    np.savez_compressed(folder / "truth.npz", toc=model.toc(tmpl), z_s=z_s, z_p=z_p, z_t=z_t, r=p["r"],
                        s=p["s"], t=t)
    meta = {"id": scan_id(k), "side": p["side"], "edge": edge, "generator": asdict(cfg),
            "find": {key: (val.tolist() if isinstance(val, np.ndarray) else val) for key, val in p.items()},
            "model_digest": model.digest}
    (folder / "meta.json").write_text(json.dumps(meta, indent=1))


def find_albedo(colours: np.ndarray, uv: np.ndarray, face_uv: np.ndarray, faces: np.ndarray, size: int,
                tone: np.ndarray) -> np.ndarray:
    """(size, size, 3) sRGB 0-255 base colour texture from per-vertex FIND colours (V, 3) in
    (0, 1): linear interpolation between the atlas's UV corners (one triangulation of all of
    them; texels between charts are never looked up), nearest outside, rescaled so its mean is
    the skin ``tone``."""
    corner_uv = uv[face_uv].reshape(-1, 2)
    corner_col = colours[faces].reshape(-1, 3)
    ys, xs = np.mgrid[0:size, 0:size]
    texel = np.stack([(xs.ravel() + 0.5) / size, 1.0 - (ys.ravel() + 0.5) / size], 1)
    img = LinearNDInterpolator(corner_uv, corner_col)(texel)
    holes = ~np.isfinite(img[:, 0])
    img[holes] = NearestNDInterpolator(corner_uv, corner_col)(texel[holes])
    img = img.reshape(size, size, 3) * 255.0
    return np.clip(img * (np.asarray(tone, float) / img.reshape(-1, 3).mean(0)), 0, 255)


def standin_digest(model: FootModel, cfg: StandInConfig) -> str:
    """Hash of the model, the generator settings and the generating/baking code."""
    h = hashlib.sha1(json.dumps([model.digest, asdict(cfg)], sort_keys=True).encode())
    foot = Path(__file__).resolve().parents[1]
    for name in ("standins/scans.py", "model/fit.py", "model/solver.py", "model/find.py", "standins/skin.py",
                 "io/objfile.py", "geometry/toc.py"):
        h.update((foot / name).read_bytes())
    return h.hexdigest()[:12]


def scan_complete(folder: Path) -> bool:
    return all((folder / n).is_file() for n in ("mesh.obj", "texture.png", "meta.json", BAKED))


def ensure_scans(cache_dir=None, model: FootModel | None = None,
                 cfg: StandInConfig = StandInConfig(), progress: bool = True,
                 ids=None) -> list[Path]:
    """The stand-in scan folders ``CACHE/scans/DIGEST/scan_0k``, generated and baked when missing.

    ``ids`` restricts the work (and the returned list) to some scan numbers.
    """
    cache = Path(cache_dir) if cache_dir is not None else default_cache_dir()
    model = model or default_model()
    root = cache / "scans" / standin_digest(model, cfg)
    ids = list(range(cfg.n_scans)) if ids is None else [int(k) for k in ids]
    bad = [k for k in ids if not 0 <= k < cfg.n_scans]
    if bad:
        raise ValueError(f"stand-in scan numbers must be in 0..{cfg.n_scans - 1}, got {bad}")
    folders = {k: root / scan_id(k) for k in ids}
    todo = [k for k in ids if not scan_complete(folders[k])]
    if todo:
        check_writable(root)  # before minutes of work
    for k in tqdm(todo, desc="stand-in scans", disable=not progress or not todo):
        tmp = root / f".{scan_id(k)}.tmp{os.getpid()}"
        make_standin(tmp, k, model, cfg)
        bake(tmp, model)
        replace_folder(tmp, folders[k])
    return [folders[k] for k in ids]
