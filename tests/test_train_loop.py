"""Training runs: exact resume, corrupt samples, held-out scans, the CLI and its outputs."""
from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest
import torch

from tests.helpers.shards import make_shards
from train.config import AugConfig
from train.data import StreamSpec, TrainStream, ValStream
from train.loop import train_from_dict

TINY = {"width": 48, "height": 64, "batch_size": 2, "model": {"widths": [8, 16, 32]},
        "toc_box_m": [0.27, 0.11, 0.15], "val_every": 0, "ckpt_every": 0, "log_every": 1,
        "val_max_samples": 4, "optim": {"warmup_steps": 1, "lr": 0.003}, "device": "cpu"}


@pytest.fixture(scope="module")
def shards(tmp_path_factory):
    d = tmp_path_factory.mktemp("shards")
    make_shards(d, n_per_scan=4, corrupt=2)
    return str(d)


def _ckpt(out):
    return torch.load(os.path.join(out, "last.ckpt"), weights_only=True)


def test_resume_is_bit_for_bit(shards, tmp_path):
    base = {**TINY, "data": shards, "steps": 5, "workers": 2}
    train_from_dict(base, {"out": str(tmp_path / "straight")})
    train_from_dict(base, {"out": str(tmp_path / "split"), "stop_at": 3})
    middle = _ckpt(tmp_path / "split")
    assert middle["step"] == 3
    train_from_dict(base, {"out": str(tmp_path / "split")})  # resumes at the odd step 3
    a, b = _ckpt(tmp_path / "straight"), _ckpt(tmp_path / "split")
    assert a["step"] == b["step"] == 5
    for k, v in a["model"].items():
        assert torch.equal(v, b["model"][k]), k
    assert any(not torch.equal(v, middle["model"][k]) for k, v in b["model"].items())
    assert a["data"] == b["data"] and a["skipped"] == b["skipped"]
    sa, sb = a["optimizer"]["state"], b["optimizer"]["state"]
    assert all(torch.equal(sa[i]["exp_avg_sq"], sb[i]["exp_avg_sq"]) for i in sa)


def test_corrupt_samples_are_skipped_and_counted(shards, tmp_path):
    out = tmp_path / "run"
    m = train_from_dict({**TINY, "data": shards, "out": str(out), "steps": 12, "workers": 0})
    ck = _ckpt(out)
    # 14 samples/epoch of which 2 corrupt; 12 steps x 2 = 24 good samples > 2 epochs of 10 train
    assert ck["step"] == 12 and ck["skipped"] >= 4
    assert m["n_samples"] == 4 and m["train_skipped"] == ck["skipped"]
    assert 0.0 <= m["mask_iou"] <= 1.0 and m["toc_err_mm_mean"] > 0


def test_validation_scans_are_held_out(shards):
    from foot.io.shards import shard_urls
    urls = tuple(shard_urls(shards))
    spec = StreamSpec(urls, (64, 48), AugConfig(), 3, 0, scans=frozenset({"scan_02"}), exclude=True)
    it = iter(TrainStream(spec, 0, 1, 0))
    train_keys = {k for _ in range(8) for k in next(it)["key"]}
    assert train_keys and not any(k.startswith("scan_02") for k in train_keys)
    assert {k[:7] for k in train_keys} == {"scan_00", "scan_01"}
    val = ValStream(StreamSpec(urls, (64, 48), AugConfig(), 3, 0, scans=frozenset({"scan_02"}),
                               augment=False), 100)
    val_keys = [k for b in val for k in b["key"]]
    assert sorted(val_keys) == [f"scan_02_{i:03d}" for i in range(4)]


def _cli(*args, cwd=None):
    env = {**os.environ, "OMP_NUM_THREADS": "1", "OMP_WAIT_POLICY": "PASSIVE"}
    return subprocess.run([sys.executable, "-m", *args], capture_output=True, text=True, env=env, cwd=cwd)


def test_cli_writes_checkpoint_metrics_grids_and_logs(shards, tmp_path):
    out = tmp_path / "cli"
    r = _cli("train", f"data={shards}", f"out={out}", "steps=4", "width=48", "height=64",
             "batch_size=2", "workers=0", "model.widths=[8,16,32]", "toc_box_m=[0.27,0.11,0.15]",
             "val_every=2", "device=cpu")
    assert r.returncode == 0, r.stderr[-2000:]
    ck = _ckpt(out)
    assert ck["config"]["steps"] == 4 and ck["config"]["width"] == 48 and ck["train_size"] == [64, 48]
    doc = json.loads((out / "metrics.json").read_text())
    for k in ("mask_iou", "toc_err_median", "toc_err_mm_mean", "normal_err_median_deg",
              "toc_within_1sigma", "toc_within_2sigma"):
        assert k in doc["metrics"]
    assert doc["config"]["data"] == shards
    assert len((out / "metrics.jsonl").read_text().splitlines()) == 2
    assert sorted(p.name for p in (out / "grids").iterdir()) == ["step_000002.png", "step_000004.png"]
    assert any((out / "tb").iterdir())
    again = _cli("train", f"data={shards}", f"out={out}", "steps=4", "width=48", "height=64",
                 "batch_size=2", "workers=0", "model.widths=[8,16,32]", "device=cpu")
    assert again.returncode == 0 and "nothing to do" in again.stdout + again.stderr


def test_cli_errors_name_the_problem(tmp_path):
    r = _cli("train", f"data={tmp_path / 'nowhere'}", f"out={tmp_path / 'o'}", "steps=1")
    assert r.returncode == 2 and str(tmp_path / "nowhere") in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    h = _cli("train", "--help")
    assert h.returncode == 0 and "python -m train data=DIR out=DIR" in h.stdout


def test_unknown_train_keys_are_named():
    from foot.config import from_dict
    from train.config import TrainConfig
    with pytest.raises(ValueError, match="unknown TrainConfig keys"):
        from_dict(TrainConfig, {"stepz": 3})


def test_scan_split_rules():
    from train.data import scan_of, split_scans
    counts = {"scan_00": 3, "scan_01": 2, "scan_02": 5}
    assert split_scans(counts, None) == {"scan_02"}
    assert split_scans(counts, ("scan_00",)) == {"scan_00"}
    assert split_scans(counts, ()) == frozenset()
    assert split_scans({"scan_00": 3}, None) == frozenset()
    with pytest.raises(ValueError, match="scan_09"):
        split_scans(counts, ("scan_09",))
    with pytest.raises(ValueError, match="no training scans"):
        split_scans(counts, tuple(counts))
    assert scan_of({"foot": {"scan": "scan_03", "side": "left"}}) == "scan_03"  # synth's labels
    assert scan_of({"scan_id": "a"}) == "a" and scan_of({"scan": {"id": 7}}) == "7"
    with pytest.raises(ValueError, match="scan id"):
        scan_of({"camera": {}})


def test_epochs_set_the_number_of_steps(shards, tmp_path):
    # 3 scans x 4 views + 2 corrupt ones labelled scan_00 (counted: their JSON is fine);
    # scan_02 held out -> 10 training samples, batch 2 -> 5 steps
    train_from_dict({**TINY, "data": shards, "out": str(tmp_path / "ep"), "epochs": 1, "workers": 0,
                     "val_every": 0})
    assert _ckpt(tmp_path / "ep")["step"] == 5


def test_init_starts_from_another_checkpoints_weights(shards, tmp_path):
    """init=CKPT (fine-tuning): the new run's step-0 weights are the exported fp16 ones, its
    optimiser starts fresh, and a network that does not match is named."""
    from train.checkpoint import export_checkpoint

    base = {**TINY, "data": shards, "workers": 0}
    train_from_dict(base, {"out": str(tmp_path / "a"), "steps": 4})
    export_checkpoint(tmp_path / "a" / "last.ckpt", tmp_path / "a.ckpt")
    shipped = torch.load(tmp_path / "a.ckpt", weights_only=True)["model"]
    train_from_dict(base, {"out": str(tmp_path / "c"), "steps": 3, "init": str(tmp_path / "a.ckpt"),
                           "optim": {"lr": 0.0, "warmup_steps": 1}})
    c = _ckpt(tmp_path / "c")
    assert c["step"] == 3 and c["config"]["init"] == str(tmp_path / "a.ckpt")
    conv = [k for k, v in shipped.items() if v.is_floating_point() and "running" not in k and v.ndim == 4]
    assert conv and all(torch.allclose(c["model"][k], shipped[k].float()) for k in conv)  # lr 0: unchanged
    with pytest.raises(ValueError, match="was trained with model"):
        train_from_dict({**base, "model": {"widths": [8, 16, 24]}},
                        {"out": str(tmp_path / "d"), "steps": 1, "init": str(tmp_path / "a.ckpt")})


def test_shards_decode_through_the_val_stream(tmp_path):
    from train.config import AugConfig
    from train.data import StreamSpec, ValStream, list_scans
    urls = make_shards(tmp_path, n_per_scan=2, corrupt=1)
    assert list_scans(urls) == {"scan_00": 3, "scan_01": 2, "scan_02": 2}
    spec = StreamSpec(tuple(urls), (64, 48), AugConfig(), 2, 0)
    batches = list(ValStream(spec, 100))
    n = sum(b["image"].shape[0] for b in batches)
    assert n == 6 and sum(b["skipped"] for b in batches) == 1
    b = batches[0]
    assert b["image"].shape == (2, 3, 64, 48) and b["toc"].shape == (2, 3, 64, 48)
    v = b["valid"][:, 0]
    assert v.any() and torch.allclose(b["normal"].norm(dim=1)[v], torch.ones(()), atol=1e-4)
    assert float(b["toc"].permute(0, 2, 3, 1)[v].min()) >= 0 and float(b["toc"].max()) <= 1
    assert json.loads(json.dumps(b["key"]))  # keys are plain strings
