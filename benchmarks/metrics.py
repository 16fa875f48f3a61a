"""Time and sanity-check foot.metrics.evaluate on a foot-sized ellipsoid.

Usage: python -m benchmarks.metrics [--faces-subdiv S] [--seed N]
Prints a table: case, samples per mesh, seconds, chamfer mean / median / RMSE (mm), normal
mean (deg). Expected: 'identical' 0; 'offset 1 mm' (every vertex moved 1 mm along its
normal) about 1 mm; 'flipped' about 180 deg.
"""
from __future__ import annotations

import argparse
import time

import trimesh

from foot.geometry import vertex_normals
from foot.metrics import evaluate


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--faces-subdiv", type=int, default=6, help="icosphere subdivisions")
    parser.add_argument("--seed", type=int, default=0, help="sampling seed")
    args = parser.parse_args(argv)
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


if __name__ == "__main__":
    main()
