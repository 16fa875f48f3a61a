"""reconstruct.measure on what reconstructions get wrong: a skirted sole, holes, a lump on
top, the leg above the cut; each against the shape's known length, widths and girth."""
import numpy as np
import pytest
import trimesh

from reconstruct.measure import MeasureSettings, measure

L, W, H = 0.26, 0.10, 0.06  # box foot (metres)
A, B, C = 0.13, 0.05, 0.035  # ellipsoid foot semi-axes (metres), centred over the floor


def _box(extents, centre):
    m = trimesh.creation.box(extents=extents).subdivide().subdivide()
    m.apply_translation(centre)
    return m


def _join(*meshes):
    m = trimesh.util.concatenate(list(meshes))
    return np.asarray(m.vertices), np.asarray(m.faces)


def _mm(m):
    return np.array([m.length_mm, m.ball_width_mm, m.heel_width_mm, m.ball_girth_mm, m.instep_height_mm])


BOX = 1000 * np.array([L, W, W, 2 * (W + H), H])


def _ellipsoid():
    s = trimesh.creation.icosphere(subdivisions=5, radius=1.0)
    return s.vertices * [A, B, C] + [A, 0.0, C], np.asarray(s.faces)


def _ellipsoid_truth():
    k = np.sqrt(1 - 0.2**2)  # the ball section at 60 % of the length
    e1, e2 = B * k, C * k
    h = ((e1 - e2) / (e1 + e2)) ** 2
    girth = np.pi * (e1 + e2) * (1 + 3 * h / (10 + np.sqrt(4 - 3 * h)))  # Ramanujan
    return 1000 * np.array([2 * A, 2 * B * k, 2 * B * 0.8, girth, 2 * C])


def test_a_skirted_sole_sets_no_extreme():
    """A 3 mm flange 1 cm wider than the foot all round (a closed sole flaring out)."""
    foot = _box((L, W, H), (L / 2, 0, H / 2))
    skirt = _box((L + 0.02, W + 0.02, 0.003), (L / 2, 0, 0.0015))
    v, f = _join(foot, skirt)
    assert np.allclose(_mm(measure(v, f)), BOX, atol=1e-6)
    naive = measure(v, f, settings=MeasureSettings(skirt=0.0))
    assert naive.length_mm > BOX[0] + 19 and naive.ball_width_mm > BOX[1] + 19  # what the skirt did


def test_holes_are_bridged_as_a_tape_spans_them():
    """The top of the ball section and of the instep missing: girth is the tape's (convex
    hull), the instep the median of the sections around it."""
    v, f = _ellipsoid()
    c = v[f].mean(axis=1)
    ball_u, inst_u = 0.6 * 2 * A, 0.5 * 2 * A
    hole = (c[:, 2] > 1.85 * C) & ((np.abs(c[:, 0] - ball_u) < 0.004) | (np.abs(c[:, 0] - inst_u) < 0.004))
    m = measure(v, f[~hole])
    # the tape's chord across the hole is about 1.3 mm shorter than the arc it spans
    assert np.allclose(_mm(m), _ellipsoid_truth(), atol=[0.3, 0.3, 0.3, 1.5, 0.3])
    from foot.geometry.mesh import plane_segments
    seg, _ = plane_segments(v, f[~hole], m.landmarks["ball_medial"], np.array([1.0, 0.0, 0.0]))
    assert np.linalg.norm(seg[:, 1] - seg[:, 0], axis=1).sum() < _ellipsoid_truth()[3] - 20  # the old sum


def test_a_lump_on_top_does_not_raise_the_instep():
    v, f = _ellipsoid()
    lump = trimesh.creation.icosphere(subdivisions=3, radius=0.005)
    lv = lump.vertices + [A, 0.0, 2 * C]
    both = _join(trimesh.Trimesh(v, f), trimesh.Trimesh(lv, lump.faces))
    assert measure(*both).instep_height_mm == pytest.approx(1000 * 2 * C, abs=0.3)
    assert measure(*both, settings=MeasureSettings(instep_window=0.0)).instep_height_mm > 1000 * 2 * C + 4


def test_the_leg_above_the_cut_is_ignored():
    foot = _box((L, W, H), (L / 2, 0, H / 2))
    leg = trimesh.creation.cylinder(radius=0.03, height=0.4, sections=48)
    leg.apply_translation((0.05, 0, 0.22))
    v, f = _join(foot, leg)
    m = measure(v, f)
    assert np.allclose(_mm(m), BOX, atol=1e-6)
    assert m.landmarks["toe"][0] > m.landmarks["heel"][0]  # the leg stands over the heel
