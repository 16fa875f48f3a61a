"""foot.geometry.metrics.evaluate: the paper's chamfer / normal metrics on analytic meshes."""
import json

import numpy as np
import pytest
import trimesh

from foot.geometry.mesh import cut_below, face_areas
from foot.geometry.metrics import evaluate

N = 2000  # samples per mesh in the fast tests


def _box(extents, bottom=0.0, subdivisions=0):
    m = trimesh.creation.box(extents=extents)
    for _ in range(subdivisions):
        m = m.subdivide()
    return m.vertices + [0.0, 0.0, extents[2] / 2 + bottom], m.faces


def _ellipsoid(scale=(0.13, 0.05, 0.035), subdivisions=4):
    s = trimesh.creation.icosphere(subdivisions=subdivisions, radius=1.0)
    return s.vertices * scale + [0.0, 0.0, scale[2]], s.faces


def test_identical_meshes_give_zero():
    mesh = _ellipsoid()
    res = evaluate(mesh, mesh, n=N, seed=3)
    assert res["chamfer_mm"]["mean"] < 1e-6 and res["chamfer_mm"]["rmse"] < 1e-6
    assert res["normal_deg"]["mean"] < 1e-3
    assert res["pairs"] == 2 * N
    json.dumps(res)  # plain floats
    assert res["settings"] == {"cut": 0.10, "n": N, "seed": 3, "exclude": False}


def test_shift_of_a_flat_slab_gives_one_mm():
    v, f = _box((0.3, 0.3, 0.01), subdivisions=2)
    res = evaluate((v + [0.0, 0.0, 0.001], f), (v, f), n=N, seed=1)
    # top and bottom (0.18 m^2) are 1 mm off, the side walls (0.012 m^2) about 0 mm
    assert res["chamfer_mm"]["mean"] == pytest.approx(0.18 / 0.192, abs=0.02)
    assert res["chamfer_mm"]["median"] == pytest.approx(1.0, abs=1e-6)
    for side in ("pred_to_gt", "gt_to_pred"):
        assert res[side]["chamfer_mm"]["median"] == pytest.approx(1.0, abs=1e-6)
        assert res[side]["pairs"] == N


def test_inflated_ellipsoid_distance_and_exact_closest_point():
    # a sphere grown by 1 mm: exact point-to-surface distance is ~1 mm everywhere, while
    # the nearest vertex of this coarse mesh would be several mm away
    s = trimesh.creation.icosphere(subdivisions=2, radius=0.04)
    gt = (s.vertices + [0, 0, 0.04], s.faces)
    pred = (s.vertices * (0.041 / 0.04) + [0, 0, 0.04], s.faces)
    res = evaluate(pred, gt, n=N, seed=0)
    assert res["chamfer_mm"]["mean"] == pytest.approx(1.0, abs=0.1)
    assert res["normal_deg"]["mean"] < 0.5  # same facets, parallel normals


def test_flipped_winding_gives_180_degrees():
    v, f = _ellipsoid()
    res = evaluate((v, f[:, ::-1]), (v, f), n=N, seed=0)
    assert res["normal_deg"]["median"] == pytest.approx(180.0, abs=1e-3)
    assert res["normal_deg"]["mean"] > 179.0
    assert res["chamfer_mm"]["mean"] < 1e-6


def test_cut_is_respected_and_clips_straddling_triangles():
    tall, short = _box((0.2, 0.1, 0.3)), _box((0.2, 0.1, 0.2))
    # below the 10 cm cut both boxes are the same open box: no error
    assert evaluate(tall, short, n=N, seed=0)["chamfer_mm"]["mean"] < 1e-6
    # with a cut above both tops, the different tops show
    assert evaluate(tall, short, cut=0.5, n=N, seed=0)["chamfer_mm"]["mean"] > 10.0
    # 12-triangle box: every side triangle straddles 0.1, and the clipped area is exact
    cv, cf = cut_below(*tall, 0.1)
    assert cv[:, 2].max() <= 0.1 + 1e-12
    assert face_areas(cv, cf).sum() == pytest.approx(0.2 * 0.1 + 2 * (0.2 + 0.1) * 0.1)


def test_exclude_region():
    gt = _ellipsoid()
    pred = (gt[0] + np.where(gt[0][:, :1] > 0.05, [0.0, 0.0, 0.005], 0.0), gt[1])  # toes off
    full = evaluate(pred, gt, n=N, seed=0)
    by_fn = evaluate(pred, gt, n=N, seed=0, exclude=lambda p: p[:, 0] > 0.04)
    by_mask = evaluate(pred, gt, n=N, seed=0, exclude=gt[0][:, 0] > 0.04)
    assert full["chamfer_mm"]["mean"] > 0.5
    assert by_fn["chamfer_mm"]["mean"] < 0.2 * full["chamfer_mm"]["mean"]
    assert by_mask["chamfer_mm"]["mean"] < 0.2 * full["chamfer_mm"]["mean"]
    assert 0 < by_fn["excluded"]["gt_to_pred"] < N and by_fn["pairs"] < 2 * N


def test_seed_reproducible_and_matters():
    v, f = _ellipsoid()
    pred = (v * 1.01, f)
    a, b = evaluate(pred, (v, f), n=500, seed=5), evaluate(pred, (v, f), n=500, seed=5)
    c = evaluate(pred, (v, f), n=500, seed=6)
    assert a == b and a["chamfer_mm"]["mean"] != c["chamfer_mm"]["mean"]


@pytest.mark.parametrize("case", ["empty", "nan", "above_cut", "bad_exclude"])
def test_bad_input(case):
    v, f = _ellipsoid(subdivisions=1)
    pred, gt, kw = (v, f), (v, f), {}
    if case == "empty":
        pred, match = (np.zeros((0, 3)), np.zeros((0, 3), int)), "pred: empty"
    elif case == "nan":
        bad = v.copy()
        bad[2, 1] = np.nan
        gt, match = (bad, f), "gt: .*NaN"
    elif case == "above_cut":
        pred, match = (v + [0, 0, 0.5], f), "below the cut"
    else:
        kw, match = {"exclude": np.zeros(3, bool)}, "boolean mask"
    with pytest.raises(ValueError, match=match):
        evaluate(pred, gt, n=100, **kw)


def test_paper_settings_on_the_model_foot():
    from foot.geometry.mesh import vertex_normals
    from foot.model.numpy_model import default_model

    model = default_model()
    v, f = model.posed()
    grown = v + 0.0005 * vertex_normals(v, f)  # 0.5 mm outwards everywhere
    res = evaluate((grown, f), (v, f))  # the paper's settings: 10 cm cut, 10,000 samples
    assert res["pairs"] == 20000 and res["settings"]["n"] == 10000
    assert res["chamfer_mm"]["median"] == pytest.approx(0.5, abs=0.03)
    assert res["normal_deg"]["median"] < 2.0
