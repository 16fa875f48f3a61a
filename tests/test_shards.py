"""foot.io.shards: round trip, atomicity, resume listing, webdataset compatibility."""
import json
import os

import numpy as np
import pytest

from foot.io import shards
from foot.io.exr import encode_maps


def _sample(key: str, rng: np.random.Generator, h: int = 6, w: int = 5) -> dict:
    maps = {
        "rgb": rng.random((h, w, 3)).astype(np.float32),
        "toc": rng.random((h, w, 3)).astype(np.float32),
        "mask": (rng.random((h, w)) > 0.5).astype(np.float32),
        "depth": rng.random((h, w)).astype(np.float32),
    }
    label = {"id": key, "seed": int(rng.integers(1 << 30)), "K": np.eye(3), "f": np.float32(2.5)}
    return {"__key__": key, "exr": encode_maps(maps), "json": label, "_maps": maps}


@pytest.fixture
def samples():
    rng = np.random.default_rng(7)
    return [_sample(f"s{i:04d}", rng) for i in range(3)]


def test_names():
    assert shards.shard_name(0) == "shard-000000.tar"
    assert shards.shard_name(42) == "shard-000042.tar"
    assert shards.index_name(42) == "shard-000042.json"
    with pytest.raises(ValueError):
        shards.shard_name(-1)


def test_round_trip(tmp_path, samples):
    path = shards.write_shard(tmp_path, 3, samples, failed=[{"key": "s0009", "reason": "boom"}])
    assert path == tmp_path / "shard-000003.tar"
    got = list(shards.iter_shard(path))
    assert [k for k, _, _ in got] == [s["__key__"] for s in samples]
    for (key, maps, label), s in zip(got, samples):
        np.testing.assert_array_equal(maps["toc"], s["_maps"]["toc"])  # float32: exact
        np.testing.assert_allclose(maps["rgb"], s["_maps"]["rgb"], atol=1e-3)  # half
        assert label["seed"] == s["json"]["seed"]
        assert label["K"] == np.eye(3).tolist()
        assert label["f"] == 2.5
    idx = json.loads((tmp_path / "shard-000003.json").read_text())
    assert idx == {"index": 3, "keys": ["s0000", "s0001", "s0002"], "count": 3,
                   "failed": [{"key": "s0009", "reason": "boom"}]}
    assert shards.complete_shards(tmp_path) == {3: ["s0000", "s0001", "s0002"]}
    assert shards.shard_urls(tmp_path) == [str(path)]


def test_incomplete_and_temp_files_ignored(tmp_path, samples):
    shards.write_shard(tmp_path, 0, samples[:1])
    shards.write_shard(tmp_path, 1, samples[1:])
    (tmp_path / "shard-000001.json").unlink()  # tar without index: interrupted before the index
    (tmp_path / ".shard-000002.tar.tmp123").write_bytes(b"partial")  # killed mid-write
    (tmp_path / "shard-000004.tar").write_bytes(b"junk")
    (tmp_path / "shard-000004.json").write_text('{"index": 4, "keys": ["a"], "count": 1}')
    (tmp_path / "shard-000005.tar").write_bytes(b"")
    (tmp_path / "shard-000005.json").write_text("{not json")
    assert shards.complete_shards(tmp_path) == {0: ["s0000"]}
    assert shards.shard_urls(tmp_path) == [str(tmp_path / "shard-000000.tar")]


def test_index_must_agree_with_tar(tmp_path, samples):
    shards.write_shard(tmp_path, 0, samples)
    idx = tmp_path / "shard-000000.json"
    doc = json.loads(idx.read_text())
    doc["keys"] = doc["keys"][:2]
    doc["count"] = 2
    idx.write_text(json.dumps(doc))
    assert shards.complete_shards(tmp_path) == {}
    assert 0 in shards.complete_shards(tmp_path, verify=False)


def test_atomic_no_tar_visible_on_failure(tmp_path, samples, monkeypatch):
    """A crash while the tar is written leaves neither the tar, the index nor a temp file."""
    seen = []

    def exploding_add(tar, name, data):
        seen.append(sorted(p.name for p in tmp_path.iterdir()))
        raise RuntimeError("disk full")

    monkeypatch.setattr(shards, "_add_member", exploding_add)
    with pytest.raises(RuntimeError):
        shards.write_shard(tmp_path, 0, samples)
    assert seen and not any(n == "shard-000000.tar" for n in seen[0])  # only a temp name then
    assert list(tmp_path.iterdir()) == []


def test_rewrite_replaces_old_index_first(tmp_path, samples, monkeypatch):
    shards.write_shard(tmp_path, 0, samples)

    def exploding_add(tar, name, data):
        raise RuntimeError("killed")

    monkeypatch.setattr(shards, "_add_member", exploding_add)
    with pytest.raises(RuntimeError):
        shards.write_shard(tmp_path, 0, samples[:1])
    assert shards.complete_shards(tmp_path) == {}  # old tar stays but is no longer vouched for


def test_bad_samples(tmp_path, samples):
    for bad, msg in [({"__key__": "a.b", "exr": b"", "json": {}}, "bad __key__"),
                     ({"__key__": "", "exr": b"", "json": {}}, "bad __key__"),
                     ({"__key__": "a", "exr": "str", "json": {}}, "bytes"),
                     ({"__key__": "a", "exr": b"", "json": "x"}, "dict")]:
        with pytest.raises(ValueError, match=msg):
            shards.write_shard(tmp_path, 0, [bad])
    with pytest.raises(ValueError, match="duplicate"):
        shards.write_shard(tmp_path, 0, [samples[0], samples[0]])
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(FileNotFoundError, match="shard-000009"):
        list(shards.iter_shard(tmp_path / "shard-000009.tar"))


def test_webdataset_reads_same_keys(tmp_path, samples):
    wds = pytest.importorskip("webdataset")
    shards.write_shard(tmp_path, 0, samples[:2])
    shards.write_shard(tmp_path, 1, samples[2:])
    ds = wds.WebDataset(shards.shard_urls(tmp_path), shardshuffle=False)
    decoded = [shards.decode_wds_sample(s) for s in ds]
    assert [k for k, _, _ in decoded] == [s["__key__"] for s in samples]
    for (_, maps, label), s in zip(decoded, samples):
        np.testing.assert_array_equal(maps["depth"], s["_maps"]["depth"])
        assert label["id"] == s["__key__"]


def test_reproducible_bytes(tmp_path, samples):
    a = shards.write_shard(tmp_path / "a", 0, samples).read_bytes()
    b = shards.write_shard(tmp_path / "b", 0, samples).read_bytes()
    assert a == b
    assert not any(n.startswith(".") for n in os.listdir(tmp_path / "a"))


def test_cli_summary(tmp_path, samples, capsys):
    shards.write_shard(tmp_path, 0, samples[:2], failed=[{"key": "x", "reason": "timeout"}])
    shards.write_shard(tmp_path, 1, samples[2:])
    assert shards.main([f"folder={tmp_path}"]) == 0
    assert "2 complete shards, 3 samples, 1 failed renders, 0 incomplete" in capsys.readouterr().out
    (tmp_path / "shard-000001.json").unlink()
    assert shards.main([f"folder={tmp_path}"]) == 1
    assert "incomplete: shard-000001.tar" in capsys.readouterr().out
