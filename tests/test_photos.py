"""pipeline.photos: the pieces around the commands (photo intake, sizes, outputs, errors)."""
from __future__ import annotations

import json

import numpy as np
import pytest
from PIL import Image

from pipeline.photos_config import PhotosConfig
from pipeline.photos_run import list_photos, upright_copy
from pipeline.photos_page import shoe_sizes, write_measurements


def test_photos_are_turned_upright_and_resized(tmp_path):
    exif = Image.Exif()
    exif[0x0112] = 6  # stored landscape, shown portrait
    Image.fromarray(np.zeros((300, 400, 3), np.uint8)).save(tmp_path / "a.jpg", exif=exif)
    assert upright_copy(tmp_path / "a.jpg", tmp_path / "out" / "a.png", 640) == (480, 640)
    assert Image.open(tmp_path / "out" / "a.png").size == (480, 640)


def test_too_few_or_unreadable_photos_are_named(tmp_path):
    with pytest.raises(FileNotFoundError, match="photo folder not found"):
        list_photos(tmp_path / "none", 3)
    (tmp_path / "p").mkdir()
    Image.fromarray(np.zeros((8, 8, 3), np.uint8)).save(tmp_path / "p" / "x.jpg")
    with pytest.raises(ValueError, match="1 photos .* need at least 3"):
        list_photos(tmp_path / "p", 3)
    (tmp_path / "p" / "bad.jpg").write_bytes(b"not a jpeg")
    with pytest.raises(ValueError, match="cannot read photo .*bad.jpg"):
        upright_copy(tmp_path / "p" / "bad.jpg", tmp_path / "o.png", 64)
    from foot.config import from_dict
    with pytest.raises(ValueError, match="images=DIR and out=DIR"):
        from_dict(PhotosConfig, {"images": "x"})
    with pytest.raises(ValueError, match="board must be one of .*aruco_a3"):
        from_dict(PhotosConfig, {"images": "x", "out": "y", "board": "a4_sheet"})


def test_shoe_sizes_follow_the_standard_units():
    s = shoe_sizes(265.0)  # a common adult foot
    assert s["Mondopoint"] == 265 and s["EU"] == 42.0
    assert s["UK"] == 8.0 and s["US_men"] == 9.0  # UK = (L + 15) / 8.467 - 25
    assert shoe_sizes(230.0)["EU"] < s["EU"] and shoe_sizes(230.0)["Mondopoint"] == 230


def test_measurements_json_and_csv(tmp_path):
    (tmp_path / "m.json").write_text(json.dumps({"length_mm": 251.3, "ball_width_mm": 98.1, "side": "left"}))
    m = write_measurements(tmp_path / "m.json", tmp_path)
    assert m["sizes"]["Mondopoint"] == 250
    text = (tmp_path / "measurements.csv").read_text()
    assert "length_mm,251.3" in text and "size_EU" in text
    assert json.loads((tmp_path / "measurements.json").read_text())["sizes"] == m["sizes"]


@pytest.mark.parametrize("warning", [None, "no reference in view: <scale> & more"])
def test_the_page_shows_the_warning_or_none(tmp_path, warning):
    """index.html with a sheet in view (poses.json's warning is null) and without (the
    warning, escaped)."""
    from foot.io import mesh_io
    from pipeline.photos_page import page
    from tests.helpers.synthetic import ellipsoid

    (tmp_path / "rgb").mkdir()
    Image.new("RGB", (30, 40), (200, 180, 160)).save(tmp_path / "rgb" / "0000.png")
    verts, faces, _ = ellipsoid(subdivisions=2)
    mesh_io.save_mesh(tmp_path / "foot.ply", verts, faces)
    report = {"warning": warning, "registered": ["0000"], "reprojection_px": 0.3, "pose_source": "board a4",
              "side": "right", "unregistered": []}
    text = page(tmp_path, ["0000"], report, {"length_mm": 251.3, "sizes": {"EU": 40}}, "sfm+o").read_text()
    assert "cameras from board a4" in text and "<td>length</td><td>251.3 mm</td>" in text
    assert ("&lt;scale&gt; &amp; more" in text) == (warning is not None) and "None" not in text


def test_the_page_shows_the_foot_below_the_cut_with_error_bars_and_size_ranges(tmp_path):
    """The mesh views leave out what is above the measurement height (the leg); each value
    carries its error bar and source; the sizes are the range the length's bar spans."""
    import trimesh

    from foot.io import mesh_io
    from pipeline.photos_page import foot_part, page

    foot = trimesh.creation.box(extents=(0.26, 0.1, 0.06))
    foot.apply_translation((0.13, 0, 0.03))
    leg = trimesh.creation.cylinder(radius=0.04, height=0.3)
    leg.apply_translation((0.05, 0, 0.2))
    both = trimesh.util.concatenate([foot, leg])
    mesh_io.save_mesh(tmp_path / "foot.ply", both.vertices, both.faces)
    m = {"length_mm": 262.5, "error_bars_mm": {"length_mm": 2.0}, "sources": {"length_mm": "o"},
         "settings": {"cut": 0.10}, "sizes": shoe_sizes(262.5), "size_range": {"Mondopoint": "260-265"}}
    v, f = foot_part(tmp_path / "foot.ply", m)
    assert v[np.unique(f)][:, 2].max() <= 0.10 + 1e-9 and len(f) > 0
    (tmp_path / "rgb").mkdir()
    Image.new("RGB", (30, 40), (200, 180, 160)).save(tmp_path / "rgb" / "0000.png")
    report = {"warning": None, "registered": ["0000"], "reprojection_px": 0.3, "side": "right", "unregistered": []}
    text = page(tmp_path, ["0000"], report, m, "sfm+o").read_text()
    assert "262.5 &plusmn; 2.0 mm" in text and "<td>o</td>" in text and "Mondopoint 260-265" in text
