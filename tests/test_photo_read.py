"""foot.io.photo.read_photo: every kind of photo a user may give, made here with Pillow."""
from __future__ import annotations

import struct
import zlib

import numpy as np
import pytest
from PIL import Image

from foot.io.photo import PhotoError, read_photo

RGB = (200, 120, 40)


def _png16_rgb(path, rgb16: np.ndarray) -> None:
    """A 16-bit RGB PNG (Pillow cannot write one): chunks by hand."""
    h, w, _ = rgb16.shape
    raw = b"".join(b"\x00" + rgb16[y].astype(">u2").tobytes() for y in range(h))

    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)

    ihdr = struct.pack(">IIBBBBB", w, h, 16, 2, 0, 0, 0)
    path.write_bytes(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", zlib.compress(raw))
                     + chunk(b"IEND", b""))


def test_8bit_rgb_grey_and_palette(tmp_path):
    Image.new("RGB", (6, 4), RGB).save(tmp_path / "rgb.jpg", quality=100)
    Image.new("L", (6, 4), 128).save(tmp_path / "grey.png")
    Image.new("RGB", (6, 4), RGB).convert("P", palette=Image.Palette.ADAPTIVE).save(tmp_path / "pal.png")
    Image.new("1", (6, 4), 1).save(tmp_path / "bw.png")
    got = {n: read_photo(tmp_path / n) for n in ("rgb.jpg", "grey.png", "pal.png", "bw.png")}
    for n, a in got.items():
        assert a.shape == (4, 6, 3) and a.dtype == np.float32 and 0 <= a.min() <= a.max() <= 1, n
    assert np.allclose(got["rgb.jpg"][0, 0], np.array(RGB) / 255, atol=0.03)
    assert np.allclose(got["grey.png"], 128 / 255) and np.allclose(got["bw.png"], 1.0)
    assert np.allclose(got["pal.png"][0, 0], np.array(RGB) / 255, atol=0.03)


def test_16bit_grey_is_scaled_not_clipped_to_white(tmp_path):
    """The bug of issue 24: ``.convert("RGB")`` clipped a 16-bit grey PNG to white."""
    a = np.full((4, 6), 20000, np.uint16)
    a[0, 0] = 65535
    Image.fromarray(a).save(tmp_path / "g16.png")
    got = read_photo(tmp_path / "g16.png")
    assert got.shape == (4, 6, 3)
    assert np.allclose(got[1, 1], 20000 / 65535, atol=1e-4) and np.allclose(got[0, 0], 1.0)


def test_16bit_rgb_is_scaled(tmp_path):
    a = np.zeros((4, 6, 3), np.uint16)
    a[...] = (50000, 30000, 1000)
    _png16_rgb(tmp_path / "c16.png", a)
    got = read_photo(tmp_path / "c16.png")
    assert np.allclose(got[2, 3], np.array([50000, 30000, 1000]) / 65535, atol=1 / 255)


def test_alpha_is_composited_over_white(tmp_path):
    rgba = np.zeros((4, 6, 4), np.uint8)
    rgba[..., :3] = RGB
    rgba[:, :3, 3] = 255  # left half opaque, right half clear
    Image.fromarray(rgba, "RGBA").save(tmp_path / "a.png")
    la = Image.fromarray(np.stack([np.full((4, 6), 0, np.uint8), np.full((4, 6), 128, np.uint8)], -1), "LA")
    la.save(tmp_path / "la.png")
    got = read_photo(tmp_path / "a.png")
    assert np.allclose(got[0, 0], np.array(RGB) / 255) and np.allclose(got[0, 5], 1.0)
    assert np.allclose(read_photo(tmp_path / "la.png"), 127 / 255, atol=0.01)  # black at half alpha over white


def test_cmyk_jpeg(tmp_path):
    Image.new("RGB", (6, 4), RGB).convert("CMYK").save(tmp_path / "c.jpg", quality=100)
    assert np.allclose(read_photo(tmp_path / "c.jpg")[1, 1], np.array(RGB) / 255, atol=0.05)


def test_exif_orientation_turns_the_photo_upright(tmp_path):
    a = np.zeros((30, 40, 3), np.uint8)
    a[:, :20] = 255  # stored: left half white
    exif = Image.Exif()
    exif[0x0112] = 6  # shown turned 90 degrees clockwise
    Image.fromarray(a).save(tmp_path / "e.jpg", exif=exif, quality=100)
    got = read_photo(tmp_path / "e.jpg")
    assert got.shape == (40, 30, 3)
    assert got[:18].mean() > 0.9 and got[22:].mean() < 0.1  # the white half is now on top


@pytest.mark.parametrize("kind, match", [
    ("float", "floating-point images are not accepted"),
    ("truncated", "truncated"),
    ("text", "not an image"),
    ("missing", "no such file"),
])
def test_other_kinds_are_refused_naming_the_file(tmp_path, kind, match):
    path = tmp_path / f"bad_{kind}.png"
    if kind == "float":
        path = tmp_path / "bad_float.tif"
        Image.fromarray(np.ones((4, 6), np.float32)).save(path)
    elif kind == "truncated":
        Image.fromarray(np.random.default_rng(0).integers(0, 255, (64, 64, 3), dtype=np.uint8)).save(path)
        path.write_bytes(path.read_bytes()[:300])
    elif kind == "text":
        path.write_text("not a photo")
    with pytest.raises(PhotoError, match=match) as e:
        read_photo(path)
    assert str(path) in str(e.value) and "\n" not in str(e.value)


def test_predict_and_photos_read_through_read_photo(tmp_path):
    """The two readers of photos agree on a 16-bit grey PNG (neither clips it)."""
    from pipeline.photos_run import upright_copy
    from train.inference import PredictError, load_image

    a = np.full((16, 12), 30000, np.uint16)
    Image.fromarray(a).save(tmp_path / "g.png")
    assert np.allclose(load_image(tmp_path / "g.png"), 30000 / 65535, atol=1e-4)
    upright_copy(tmp_path / "g.png", tmp_path / "o.png", 64)
    assert abs(np.asarray(Image.open(tmp_path / "o.png")).mean() - 30000 / 65535 * 255) < 1.5
    (tmp_path / "x.png").write_text("x")
    with pytest.raises(PredictError, match="x.png"):
        load_image(tmp_path / "x.png")
