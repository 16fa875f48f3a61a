"""Time and sanity-check foot.geometry.metrics.evaluate and the exact closest-point query behind it.

Usage: python -m benchmarks.metrics [faces_subdiv=6] [seed=0]
Table 1: evaluate() per case, samples per mesh, seconds, chamfer mean / median / RMSE (mm),
normal mean (deg). Expected: 'identical' 0; 'offset 1 mm' (every vertex moved 1 mm along its
normal) about 1 mm; 'flipped' about 180 deg.
Table 2: foot.geometry.toc.SurfaceQuery (libigl's AABB tree + exact triangle projection) against
trimesh.proximity.closest_point, 10,000 queries at 0-10 mm from a foot-sized ellipsoid of
about 100k faces, build included, and the largest error of each against brute force over
every triangle (metres, first 200 queries).
"""
from __future__ import annotations

import sys
import time
from dataclasses import dataclass

import numpy as np
import trimesh

from foot.config import from_cli
from foot.errors import cli_errors
from foot.geometry.mesh import sample_surface, vertex_normals
from foot.geometry.metrics import evaluate
from foot.geometry.toc import SurfaceQuery, closest_on_triangles


@dataclass(frozen=True)
class MetricsArgs:
    """The benchmark's arguments."""

    faces_subdiv: int = 6
    """Icosphere subdivisions of table 1's ellipsoid (6: 81,920 faces)."""
    seed: int = 0
    """Sampling seed of evaluate() and of table 2's queries."""


def main(argv=None) -> None:
    with cli_errors():
        args = from_cli(MetricsArgs, sys.argv[1:] if argv is None else argv, __doc__)
    s = trimesh.creation.icosphere(subdivisions=args.faces_subdiv, radius=1.0)
    v = s.vertices * [0.13, 0.05, 0.035] + [0.13, 0.0, 0.035]
    f = s.faces
    cases = {"identical": (v, f), "offset 1 mm": (v + 0.001 * vertex_normals(v, f), f),
             "flipped": (v, f[:, ::-1])}
    print(f"evaluate() on {len(f)} faces per mesh")
    print(f"{'case':<12} {'n':>6} {'s':>6} {'mean':>7} {'median':>7} {'rmse':>7} {'normal':>7}")
    for name, pred in cases.items():
        for n in (1000, 10000):
            t0 = time.perf_counter()
            r = evaluate(pred, (v, f), n=n, seed=args.seed)
            sec = time.perf_counter() - t0
            c = r["chamfer_mm"]
            print(f"{name:<12} {n:>6} {sec:>6.2f} {c['mean']:>7.3f} {c['median']:>7.3f} "
                  f"{c['rmse']:>7.3f} {r['normal_deg']['mean']:>7.2f}")

    closest_table(args.seed)


def closest_table(seed: int, n: int = 10000) -> None:
    s = trimesh.creation.uv_sphere(radius=1.0, count=[160, 160])  # about 100k faces
    v = np.asarray(s.vertices) * [0.13, 0.05, 0.035] + [0.13, 0.0, 0.035]
    f = np.asarray(s.faces)
    rng = np.random.default_rng(seed)
    print(f"\nclosest point on {len(f)} faces, {n} queries per band")
    print(f"{'band mm':<8} {'ours s':>7} {'trimesh s':>9} {'ours - brute':>13} {'trimesh - brute':>15}")
    for lo, hi in ((0, 0.1), (0, 2), (2, 5), (5, 10)):
        p, fi = sample_surface(v, f, n, rng)
        normal = trimesh.Trimesh(v, f, process=False).face_normals[fi]
        p = p + normal * rng.uniform(lo, hi, (n, 1)) * 1e-3 * rng.choice([-1, 1], (n, 1))
        t0 = time.perf_counter()
        d_ours = SurfaceQuery(v, f).closest(p)[3]
        t1 = time.perf_counter()
        d_tri = trimesh.proximity.closest_point(trimesh.Trimesh(v, f, process=False), p)[1]
        t2 = time.perf_counter()
        brute = brute_force(v, f, p[:200])
        print(f"{lo:>2}-{hi:<5} {t1 - t0:>7.3f} {t2 - t1:>9.3f} {np.abs(d_ours[:200] - brute).max():>13.2e} "
              f"{np.abs(d_tri[:200] - brute).max():>15.2e}")


def brute_force(v, f, points):
    """Distance of each point to the closest of all triangles (the reference, slow)."""
    tri = v[f]
    out = []
    for p in points:
        pp = np.repeat(p[None], len(tri), 0)
        out.append(np.linalg.norm(closest_on_triangles(pp, tri[:, 0], tri[:, 1], tri[:, 2])[0] - pp, axis=1).min())
    return np.array(out)


if __name__ == "__main__":
    main()
