"""reconstruct.measure's arch index (Cavanagh-Rodgers) and arch length on shapes whose true
values are computed by hand: prisms standing on the floor, whose footprint is their outline."""
import numpy as np
import trimesh

from reconstruct.footprint import arch_index
from reconstruct.measure import measure

H = 0.05  # prism height, metres (no leg: the wider forefoot orients the axis)


def _prism(outline):
    """A convex outline (N, 2) metres, counter-clockwise, extruded from Z = 0 to H."""
    outline = np.asarray(outline, float)
    fan = np.array([[0, k, k + 1] for k in range(1, len(outline) - 1)])
    m = trimesh.creation.extrude_triangulation(outline, fan, H)
    return np.asarray(m.vertices), np.asarray(m.faces)


def _box(x0, x1, y0, y1):
    return _prism([(x0, y0), (x1, y0), (x1, y1), (x0, y1)])


def _join(*meshes):
    vs, fs, n = [], [], 0
    for v, f in meshes:
        vs.append(v)
        fs.append(f + n)
        n += len(v)
    return np.concatenate(vs), np.concatenate(fs)


# a right foot's print: heel at x = 0, medial side +y; both edges bulge out to a point (the
# ball's extremes) at x = UB (symmetric about y = 0, so the footprint's axis is x), and a
# separate toe print lies in front of a gap
LP, W, B, UB = 0.22, 0.06, 0.012, 0.182
TOES = (0.23, 0.26, -0.02, 0.02)


def _foot():
    main = _prism([(0, -W / 2), (UB, -W / 2 - B), (LP, -W / 2), (LP, W / 2), (UB, W / 2 + B), (0, W / 2)])
    return _join(main, _box(*TOES))


def test_arch_index_of_a_print_with_separate_toes_is_the_middle_thirds_share():
    v, f = _foot()
    m = measure(v, f, side="right")
    # the main print's area: the rectangle plus two bulge triangles (apex B at UB); its middle
    # third [LP/3, 2 LP/3] lies before the apex, where each bulge is B u / UB wide
    bulge = lambda a, b: 2 * B / UB * (b ** 2 - a ** 2) / 2  # noqa: E731
    total = W * LP + B * LP
    middle = W * LP / 3 + bulge(LP / 3, 2 * LP / 3)
    assert abs(m.length_mm - 260.0) < 1e-6 and abs(m.arch_index - middle / total) < 1e-6, (m.arch_index, middle / total)
    # with the toes counted (the mistake to catch), the value would differ by about 0.02
    with_toes = (W * 0.26 / 3 + bulge(0.26 / 3, 2 * 0.26 / 3)) / (total + 0.03 * 0.04)
    assert abs(with_toes - middle / total) > 0.01


def test_arch_length_is_heel_to_the_medial_ball_point():
    v, f = _foot()
    m = measure(v, f, side="right")
    assert 0.60 < UB / 0.26 < 0.75  # the bulge's apex is the ball band's medial extreme
    assert abs(m.arch_length_mm - 1000 * UB) < 1e-6, m.arch_length_mm
    assert np.allclose(m.landmarks["ball_medial"][:2], (UB, W / 2 + B), atol=1e-9)


def test_toes_joined_by_a_narrow_neck_are_cut_at_the_sulcus():
    L0 = 0.22  # a box print, a 10 mm wide neck over 4 mm, then the toes
    v, f = _join(_box(0, L0, -W / 2, W / 2), _box(L0, L0 + 0.004, -0.005, 0.005), _box(L0 + 0.004, 0.26, -0.02, 0.02))
    ai, (u0, u1) = arch_index(v, f, np.zeros(2), np.array([1.0, 0.0]), 0.003)
    assert abs(u0) < 1e-9 and abs(u1 - L0) <= 0.0015, (u0, u1)
    assert abs(ai - 1 / 3) < 0.005, ai  # a box's thirds are equal


def test_no_footprint_without_a_down_facing_floor():
    v, f = _box(0, 0.2, -0.03, 0.03)
    up = f[np.asarray(trimesh.Trimesh(v, f, process=False).face_normals)[:, 2] > -0.5]
    assert len(up) < len(f)
    ai, _ = arch_index(v, up, np.zeros(2), np.array([1.0, 0.0]), 0.003)
    assert ai is None


def test_photos_csv_and_page_report_the_arch_measurements(tmp_path):
    import json

    from pipeline.photos_page import measurement_rows, write_measurements

    v, f = _foot()
    doc = {**measure(v, f, side="right").to_dict()}
    (tmp_path / "m.json").write_text(json.dumps(doc))
    m = write_measurements(tmp_path / "m.json", tmp_path)
    text = (tmp_path / "measurements.csv").read_text()
    assert f"arch_index,{doc['arch_index']:.3f}" in text and f"arch_length_mm,{1000 * UB:.1f}" in text
    rows = measurement_rows(m)
    assert "arch index" in rows and f"{doc['arch_index']:.3f}" in rows and "arch length" in rows
