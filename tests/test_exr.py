"""foot.io.exr: flat-channel EXR maps, precision per channel type, streams, bad input."""
import io

import numpy as np
import pytest

from foot.io import exr

H, W = 7, 9


def _maps(rng):
    n = rng.normal(size=(H, W, 3))
    return {
        "rgb": rng.random((H, W, 3)) * 4.0,
        "mask": rng.random((H, W)),
        "toc": rng.random((H, W, 3)),
        "toc_std": rng.random((H, W, 3)) * 0.01,
        "normal": n / np.linalg.norm(n, axis=-1, keepdims=True),
        "normal_unc": rng.random((H, W)) * 30,
        "depth": rng.uniform(0.2, 0.6, (H, W)),
    }


def test_channel_names():
    assert exr.channel_names("toc") == ["toc.x", "toc.y", "toc.z"]
    assert exr.channel_names("rgb") == ["rgb.R", "rgb.G", "rgb.B"]
    assert exr.channel_names("mask") == ["mask"]
    with pytest.raises(KeyError, match="unknown map"):
        exr.channel_names("albedo")


def test_round_trip_per_map(tmp_path):
    maps = _maps(np.random.default_rng(0))
    for name, arr in maps.items():
        path = tmp_path / f"{name}.exr"
        exr.write_maps(path, {name: arr})
        back = exr.read_maps(path)
        assert set(back) == {name}
        assert back[name].dtype == np.float32 and back[name].shape == arr.shape
        half = exr.MAPS[name][1] == np.float16
        tol = 2e-3 * np.abs(arr).max() if half else 1e-6 * np.abs(arr).max()
        np.testing.assert_allclose(back[name], arr, atol=tol, err_msg=name)
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temp files left


def test_stored_types(tmp_path):
    maps = _maps(np.random.default_rng(1))
    exr.write_maps(tmp_path / "a.exr", maps)
    ch = exr.read_exr(tmp_path / "a.exr")
    assert set(ch) == {c for m in maps for c in exr.channel_names(m)}
    for name in ("rgb", "mask", "normal"):
        assert all(ch[c].dtype == np.float16 for c in exr.channel_names(name)), name
    for name in ("toc", "toc_std", "normal_unc", "depth"):
        assert all(ch[c].dtype == np.float32 for c in exr.channel_names(name)), name
    exr.write_maps(tmp_path / "b.exr", {"normal": maps["normal"]}, float_normals=True)
    assert exr.read_exr(tmp_path / "b.exr")["normal.x"].dtype == np.float32


def test_toc_float32_precision():
    """TOC near 1 keeps < 1e-6 error (half would lose ~5e-4, above the 0.002 match threshold / 4)."""
    toc = (1.0 - np.random.default_rng(2).random((H, W, 3)) * 1e-3).astype(np.float64)
    back = exr.read_maps(exr.encode_maps({"toc": toc}))["toc"]
    assert np.abs(back - toc).max() < 1e-6
    half_err = np.abs(toc.astype(np.float16).astype(np.float64) - toc).max()
    assert half_err > 1e-4  # the reason TOC is float


def test_streams_and_bytes():
    maps = _maps(np.random.default_rng(3))
    data = exr.encode_maps(maps)
    assert isinstance(data, bytes) and data[:4] == b"\x76\x2f\x31\x01"  # EXR magic
    a = exr.read_maps(data)
    b = exr.read_maps(io.BytesIO(data))
    buf = io.BytesIO()
    exr.write_maps(buf, maps)
    c = exr.read_maps(buf.getvalue())
    for k in maps:
        np.testing.assert_array_equal(a[k], b[k])
        np.testing.assert_array_equal(a[k], c[k])


def test_unknown_channels_kept():
    ch = {"toc.x": np.zeros((2, 3), np.float32), "toc.y": np.ones((2, 3), np.float32),
          "toc.z": np.zeros((2, 3), np.float32), "extra": np.full((2, 3), 5, np.float16)}
    maps = exr.read_maps(_write_channels(ch))
    assert maps["toc"].shape == (2, 3, 3) and np.all(maps["toc"][..., 1] == 1)
    assert np.all(maps["extra"] == 5)


def _write_channels(ch):
    buf = io.BytesIO()
    exr.write_exr(buf, ch)
    return buf.getvalue()


def test_bad_inputs(tmp_path):
    with pytest.raises(ValueError, match="must be"):
        exr.write_maps(tmp_path / "x.exr", {"toc": np.zeros((4, 4))})  # missing channel axis
    with pytest.raises(ValueError, match="must be"):
        exr.write_maps(tmp_path / "x.exr", {"mask": np.zeros((4, 4, 3))})
    with pytest.raises(ValueError, match="others are"):
        exr.write_maps(tmp_path / "x.exr", {"mask": np.zeros((4, 4)), "depth": np.zeros((4, 5))})
    with pytest.raises(KeyError):
        exr.write_maps(tmp_path / "x.exr", {"albedo": np.zeros((4, 4, 3))})
    with pytest.raises(ValueError, match="no channels"):
        exr.write_exr(tmp_path / "x.exr", {})
    with pytest.raises(ValueError, match="2-D float16/float32"):
        exr.write_exr(tmp_path / "x.exr", {"a": np.zeros((4, 4), np.int32)})
    assert not (tmp_path / "x.exr").exists()
    with pytest.raises(FileNotFoundError, match="missing.exr"):
        exr.read_maps(tmp_path / "missing.exr")
    (tmp_path / "junk.exr").write_bytes(b"not an exr at all")
    with pytest.raises(ValueError, match="junk.exr"):
        exr.read_maps(tmp_path / "junk.exr")
    with pytest.raises(ValueError, match="<stream>"):
        exr.read_maps(b"garbage bytes")
