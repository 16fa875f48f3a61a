"""synth without Blender: spec sampling, inputs validation, label conversion, shard jobs."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from foot.geometry.camera import Camera
from foot.io.shards import complete_shards, iter_shard, read_index
from synth.assets import hdri_files, load_scan, scan_folders, texture_files
from synth.config import Appearance, CameraShell, SynthConfig
from foot.config import from_dict
from synth.jobs import ShardJob, plan_shards, run_shard, staging_dir
from synth.labels import labels_from_channels
from synth.spec import posed_vertices, sample_spec, world_vertices
from tests.helpers.commands import dataset_cfg
from tests.helpers.toy import write_toy_scan

CONF = Path(__file__).resolve().parents[1] / "conf"


@pytest.fixture(scope="module")
def toy_root(tmp_path_factory):
    root = tmp_path_factory.mktemp("scans")
    write_toy_scan(root / "toy_a")
    return root


@pytest.fixture(scope="module")
def scans(toy_root):
    return [load_scan(toy_root / "toy_a")]


def test_spec_is_a_pure_function_of_seed_and_index(scans):
    cfg = SynthConfig()
    a = json.dumps(sample_spec(cfg, scans, [], [], seed=3, index=5), sort_keys=True)
    b = json.dumps(sample_spec(cfg, scans, [], [], seed=3, index=5), sort_keys=True)
    c = json.dumps(sample_spec(cfg, scans, [], [], seed=3, index=6), sort_keys=True)
    d = json.dumps(sample_spec(cfg, scans, [], [], seed=4, index=5), sort_keys=True)
    assert a == b
    assert a != c and a != d


def test_spec_respects_ranges_and_places_the_foot(scans):
    cfg = SynthConfig()
    sides, floors = set(), set()
    for i in range(0, 40 * cfg.camera.views_per_scene, cfg.camera.views_per_scene):  # 40 scenes
        s = sample_spec(cfg, scans, [], [], seed=0, index=i)
        cam, foot = s["camera"], s["foot"]
        lo, hi = np.asarray(foot["bbox"])
        span = np.linalg.norm(hi - lo) * cam["K"][0][0] / cam["distance"] / min(cam["width"], cam["height"])
        if not cam["moved_off_leg"]:
            assert cfg.camera.framing[0] - 1e-9 <= span <= cfg.camera.framing[1] + 1e-9  # framed as training crops
        if cam["view"] == "shell" and not cam["moved_off_leg"]:
            assert cfg.camera.elevation_deg[0] - 1e-9 <= cam["elevation_deg"] <= cfg.camera.elevation_deg[1] + 1e-9
        lim = scans[0].pose_limits
        assert np.all(np.asarray(foot["z_p"]) >= lim[:, 0] - 1e-12)
        assert np.all(np.asarray(foot["z_p"]) <= lim[:, 1] + 1e-12)
        P = np.asarray(foot["placement"])
        wv = world_vertices(posed_vertices(scans[0], foot["z_p"]), P)
        assert abs(wv[:, 2].min()) < 1e-9  # sole on the floor
        assert (np.linalg.det(P[:3, :3]) < 0) == (foot["side"] != scans[0].side)  # mirrored side
        camera = Camera.from_dict(cam)
        uv, z = camera.project(wv.mean(0, keepdims=True))
        if cam["view"] != "away":
            assert z[0] > 0 and 0 <= uv[0, 0] <= camera.width and 0 <= uv[0, 1] <= camera.height
        assert camera.center[2] >= cfg.camera.min_height - 1e-9
        for d in s["distractors"]:  # clutter stands on the floor, clear of the foot
            lo, hi = np.asarray(foot["bbox"])
            assert abs(d["location"][2] - d["size"][2]) < 1e-12
            gap = np.linalg.norm(np.asarray(d["location"][:2]) - (lo + hi)[:2] / 2)
            assert gap > 0.5 * np.linalg.norm((hi - lo)[:2]) + max(d["size"][:2])
        sides.add(foot["side"])
        floors.add(s["floor"]["kind"])
    assert sides == {"left", "right"}
    assert len(floors) >= 10


def test_views_of_one_scene_share_everything_but_the_camera(scans):
    cfg = SynthConfig()
    V = cfg.camera.views_per_scene
    specs = [sample_spec(cfg, scans, [], [], seed=2, index=i) for i in range(2 * V)]
    same = ("foot", "world", "lights", "floor", "skin", "distractors")
    for s in specs[1:V]:
        assert s["scene"] == 0 and all(s[k] == specs[0][k] for k in same)
        assert s["camera"] != specs[0]["camera"]
    assert specs[V]["scene"] == 1 and specs[V]["foot"] != specs[0]["foot"]
    one = SynthConfig(camera=CameraShell(views_per_scene=1))
    assert sample_spec(one, scans, [], [], seed=2, index=1)["foot"] != sample_spec(one, scans, [], [], seed=2, index=0)["foot"]


def test_leg_rises_from_the_cap_and_is_closed_on_top(scans):
    from synth.leg import leg_meshes

    cfg = SynthConfig(appearance=Appearance(leg_prob=1.0, trouser_prob=1.0))
    for i in range(0, 24, 4):
        s = sample_spec(cfg, scans, [], [], seed=1, index=i)
        leg = s["foot"]["leg"]
        axes = np.asarray(leg["axes"])
        assert np.allclose(axes @ axes.T, np.eye(3), atol=1e-9) and np.linalg.det(axes) > 0
        assert axes[2, 2] > 0.5 and leg["start"] < 0  # up the shin, starting inside the foot
        meshes = leg_meshes(leg)
        assert set(meshes) == {"leg", "trouser"} or leg["trouser"]["start"] >= leg["length"]
        import trimesh

        v, f = meshes["leg"]
        m = trimesh.Trimesh(v, f, process=False)
        centre = np.asarray(leg["centre"]) + 0.5 * leg["length"] * axes[2]
        out = m.triangles_center - centre
        out -= np.outer(out @ axes[2], axes[2])  # radial direction
        side = np.abs(m.face_normals @ axes[2]) < 0.9
        assert (np.sum(m.face_normals[side] * out[side], 1) > 0).all()  # wound outwards
        assert v[:, 2].max() > np.asarray(s["foot"]["bbox"])[1, 2] + 0.1  # goes on above the foot
    none = SynthConfig(appearance=Appearance(leg_prob=0.0))
    assert sample_spec(none, scans, [], [], seed=1, index=0)["foot"]["leg"] is None


def test_impossible_ranges_are_refused():
    with pytest.raises(ValueError, match="camera.distance"):
        from_dict(CameraShell, {"distance": [0.6, 0.3]})
    with pytest.raises(ValueError, match="camera.elevation_deg"):
        from_dict(CameraShell, {"elevation_deg": [10, 120]})
    with pytest.raises(ValueError, match="unknown CameraShell keys"):
        from_dict(CameraShell, {"fov": 3})
    with pytest.raises(ValueError, match="shards"):
        plan_shards(10, 4, only=[5])


def test_plan_shards_covers_every_sample_once():
    plan = plan_shards(10, 4)
    assert [k for k, _ in plan] == [0, 1, 2]
    assert sorted(i for _, s in plan for i in s) == list(range(10))


def test_labels_from_channels_unblends_and_converts():
    H, W = 4, 5
    R = Camera.look_at([0.3, 0.1, 0.2], [0, 0, 0], np.eye(3), W, H).R
    n_cam = np.array([0.0, 0.0, -1.0])
    n_world = R.T @ n_cam
    ch = {"ViewLayer.Object Index.X": np.zeros((H, W)), "ViewLayer.Depth.Z": np.full((H, W), 1e10)}
    ch["ViewLayer.Object Index.X"][1:3, 1:4] = 1
    ch["ViewLayer.Depth.Z"][1:3, 1:4] = 0.4
    toc = np.array([0.2, 0.5, 0.9])
    alpha = np.zeros((H, W))
    alpha[1:3, 1:4] = 0.5  # half-covered pixels hold half the foot value in a filtered AOV
    for c, k in zip("RGB", range(3)):
        ch[f"ViewLayer.TOC.{c}"] = alpha * toc[k]
        ch[f"ViewLayer.Normal.{'XYZ'[k]}"] = np.where(alpha > 0, 0.7 * n_world[k], 0.0)
    ch["ViewLayer.TOC.A"] = alpha
    out = labels_from_channels(ch, R)
    m = out["mask"] > 0
    assert m.sum() == 6
    np.testing.assert_allclose(out["toc"][m], np.tile(toc, (6, 1)), atol=1e-6)
    np.testing.assert_allclose(out["normal"][m], np.tile(n_cam, (6, 1)), atol=1e-6)
    assert np.all(out["depth"][~m] == 0) and np.allclose(out["depth"][m], 0.4)
    assert np.all(out["toc"][~m] == 0)
    with pytest.raises(ValueError, match="lacks channel"):
        labels_from_channels({k: v for k, v in ch.items() if "Normal" not in k}, R)


class FakeRenderer:
    """Returns constant maps; fails for the indices in ``fail``."""

    def __init__(self, fail=()):
        self.fail, self.calls = set(fail), []

    def render(self, spec):
        self.calls.append(spec["index"])
        if spec["index"] in self.fail:
            raise RuntimeError(f"boom {spec['index']}")
        h, w = spec["render"]["height"], spec["render"]["width"]
        v = spec["index"] / 10
        return {"rgb": np.full((h, w, 3), v, np.float32), "mask": np.ones((h, w), np.float32),
                "toc": np.full((h, w, 3), v, np.float32), "normal": np.zeros((h, w, 3), np.float32),
                "depth": np.full((h, w), v, np.float32)}


def _job(out, scans, index, samples, retries=1):
    sc = SynthConfig()
    cfg = {"camera": json.loads(json.dumps(sc.camera.__dict__)),
           "appearance": json.loads(json.dumps(sc.appearance.__dict__)),
           "render": {**sc.render.__dict__, "width": 8, "height": 8}}
    return ShardJob(out=str(out), index=index, samples=tuple(samples), seed=1, config=cfg,
                    scans=(scans[0].folder,), retries=retries)


def test_failed_samples_are_retried_then_recorded(tmp_path, scans):
    fake = FakeRenderer(fail={2})
    stats = run_shard(_job(tmp_path, scans, 0, range(4), retries=1), renderer=fake)
    assert stats["rendered"] == 3 and stats["failed"] == 1
    assert fake.calls.count(2) == 2  # one retry
    idx = read_index(tmp_path / "shard-000000.tar")
    assert idx["keys"] == ["00000000", "00000001", "00000003"]
    assert idx["failed"][0]["key"] == "00000002" and "boom 2" in idx["failed"][0]["reason"]
    got = [(k, round(float(m["depth"][0, 0]), 6), lab["index"])
           for k, m, lab in iter_shard(tmp_path / "shard-000000.tar")]
    assert got == [("00000000", 0.0, 0), ("00000001", 0.1, 1), ("00000003", 0.3, 3)]
    assert not staging_dir(tmp_path, 0).exists()


def test_interrupted_shard_resumes_without_duplicates(tmp_path, scans):
    class Interrupt(BaseException):
        pass

    class Dying(FakeRenderer):
        def render(self, spec):
            if spec["index"] == 2:
                raise Interrupt  # like a kill: not an Exception, nothing is recorded
            return super().render(spec)

    with pytest.raises(Interrupt):
        run_shard(_job(tmp_path, scans, 0, range(4)), renderer=Dying())
    assert complete_shards(tmp_path) == {}
    again = FakeRenderer()
    stats = run_shard(_job(tmp_path, scans, 0, range(4)), renderer=again)
    assert again.calls == [2, 3] and stats["skipped"] == 2
    assert complete_shards(tmp_path) == {0: ["00000000", "00000001", "00000002", "00000003"]}
    third = FakeRenderer()
    assert run_shard(_job(tmp_path, scans, 0, range(4)), renderer=third)["skipped"] == 4
    assert third.calls == []


def test_bad_inputs_raise_one_clear_error(tmp_path, toy_root):
    from synth.dataset_run import run

    out = tmp_path / "out"
    with pytest.raises(FileNotFoundError, match="scans folder not found: .*nope"):
        run(dataset_cfg(out=str(out), scans=str(tmp_path / "nope")))
    (tmp_path / "empty").mkdir()
    with pytest.raises(ValueError, match="contains no scan folders"):
        scan_folders(tmp_path / "empty")
    with pytest.raises(ValueError, match="HDRI folder .*empty.* contains no"):
        hdri_files(tmp_path / "empty")
    with pytest.raises(ValueError, match="texture folder .*empty.* contains no"):
        texture_files(tmp_path / "empty")
    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / "sky.hdr").write_bytes(b"not an hdr" * 20)
    (bad / "wood.png").write_bytes(b"\x89PNG garbage")
    with pytest.raises(ValueError, match="HDRI .*sky.hdr"):
        run(dataset_cfg(out=str(out), scans=str(toy_root), hdri_dir=str(bad)))
    with pytest.raises(ValueError, match="floor texture .*wood.png"):
        run(dataset_cfg(out=str(out), scans=str(toy_root), texture_dir=str(bad)))
    with pytest.raises(ValueError, match="unknown scan ids"):
        run(dataset_cfg(out=str(out), scans=str(toy_root), scan_ids=["toy_z"]))
    with pytest.raises(ValueError, match="camera.distance"):
        run(dataset_cfg(out=str(out), scans=str(toy_root), camera={"distance": [1.0, 0.5]}))
    assert not out.exists()  # nothing half-written


@pytest.mark.parametrize("damage", ["no_baked", "corrupt_baked", "corrupt_texture", "no_mesh"])
def test_broken_scan_is_named(tmp_path, damage):
    folder = write_toy_scan(tmp_path / "scans" / "toy_b")
    if damage == "no_baked":
        (folder / "baked.npz").unlink()
    elif damage == "corrupt_baked":
        (folder / "baked.npz").write_bytes(b"PK\x03\x04 broken")
    elif damage == "corrupt_texture":
        (folder / "texture.png").write_bytes(b"\x89PNG broken")
    else:
        (folder / "mesh.obj").unlink()
    with pytest.raises((FileNotFoundError, ValueError), match="toy_b"):
        load_scan(folder)


def test_scan_ids_and_exclude_select_folders(tmp_path):
    for name in ("scan_a", "scan_b", "scan_c"):
        (tmp_path / name).mkdir()
    assert [Path(f).name for f in scan_folders(tmp_path, ids=["scan_a", "scan_c"])] == ["scan_a", "scan_c"]
    assert [Path(f).name for f in scan_folders(tmp_path, exclude=["scan_b"])] == ["scan_a", "scan_c"]
    with pytest.raises(ValueError, match="scan_z"):
        scan_folders(tmp_path, ids=["scan_z"])


def test_sheet_lies_under_the_foot_at_its_true_size():
    from foot.board import SHEETS
    from synth.spec import sheet_spec

    bbox = [[-0.13, -0.05, 0.0], [0.13, 0.05, 0.1]]
    s = sheet_spec("a4", bbox, np.random.default_rng(0))
    c = np.asarray(s["corners"])
    assert np.allclose(c[:, 2], 0) and s["size"] == list(SHEETS["a4"])
    sides = np.linalg.norm(np.roll(c, -1, 0) - c, axis=1)
    assert np.allclose(sides, [0.297, 0.210, 0.297, 0.210])
    assert np.linalg.norm(c.mean(0)[:2]) < 0.015  # centred under the foot
    assert sheet_spec(None, bbox, np.random.default_rng(0)) is None
    with pytest.raises(ValueError, match="sheet must be one of"):
        sheet_spec("a3", bbox, np.random.default_rng(0))


def test_training_samples_stand_on_a_sheet_at_the_set_rate_and_nothing_else_moves(scans):
    """appearance.sheet_prob puts a sheet of each kind under the foot in about that share of
    the scenes, from its own random stream: every other key of a sample stays the same."""
    from dataclasses import replace

    from foot.board import SHEETS
    never, always = (SynthConfig(appearance=replace(Appearance(), sheet_prob=p)) for p in (0.0, 1.0))
    some = SynthConfig(appearance=replace(Appearance(), sheet_prob=0.3))
    kinds, drawn = set(), 0
    for i in range(60):
        a, b, c = (sample_spec(cfg, scans, [], [], seed=2, index=i) for cfg in (never, always, some))
        assert a["sheet"] is None and b["sheet"]["kind"] in SHEETS
        kinds.add(b["sheet"]["kind"])
        drawn += c["sheet"] is not None
        strip = lambda d: {k: v for k, v in d.items() if k not in ("sheet", "config")}  # noqa: E731
        assert json.dumps(strip(a), sort_keys=True) == json.dumps(strip(b), sort_keys=True)
    assert kinds == set(SHEETS) and 8 <= drawn <= 30
    with pytest.raises(ValueError, match="sheet_prob"):
        Appearance(sheet_prob=1.5).validate()


def _image_up_world(camera: Camera) -> np.ndarray:
    """World direction of the image's up (-y of the OpenCV camera)."""
    return -np.asarray(camera.R)[1]


def test_views_as_people_take_them(scans):
    """Rolls cover the whole circle with most near a quarter turn; standing views look
    down with the toes up the image before the roll; away views aim at the floor beside
    the foot; no camera sits inside the leg."""
    from synth.leg import outside_leg
    from synth.spec import shell_camera
    cfg = SynthConfig(camera=CameraShell(standing_prob=0.3, away_prob=0.2, roll_quarter_prob=0.6))
    rng = np.random.default_rng(0)
    rolls, kinds = [], []
    leg = {"centre": [-0.07, 0.0, 0.08], "axes": np.eye(3).tolist(), "radii": [0.035, 0.03], "start": -0.01,
           "length": 0.6, "flare": 1.4, "trouser": None}
    for i in range(600):
        cam, desc = shell_camera(rng, cfg, np.array([0.0, 0.0, 0.04]), 192, 256, radius=0.14, leg=leg)
        kinds.append(desc["view"])
        rolls.append(desc["roll_deg"])
        assert np.allclose(outside_leg(cam.center, leg), cam.center)  # clear of the leg
        if desc["view"] == "standing":
            assert desc["elevation_deg"] > 30
            # undo the roll: image-up of the unrolled camera points to the toes (+X)
            c, s = np.cos(-np.radians(desc["roll_deg"])), np.sin(-np.radians(desc["roll_deg"]))
            unrolled = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]) @ np.asarray(cam.R)
            assert -unrolled[1] @ np.array([1.0, 0, 0]) > 0.2
        if desc["view"] == "away":
            assert desc["target"][2] == 0.0 and np.hypot(*desc["target"][:2]) >= cfg.camera.away_m[0] - 1e-9
    rolls = np.asarray(rolls)
    assert rolls.min() < -150 and rolls.max() > 150  # the whole circle
    near_quarter = np.abs((rolls + 45) % 90 - 45) <= cfg.camera.roll_jitter_deg + 1e-9
    assert 0.6 <= near_quarter.mean() <= 0.8  # 0.6 quarter turns + the uniform ones that land near one
    share = {k: kinds.count(k) / len(kinds) for k in ("standing", "away", "shell")}
    assert abs(share["standing"] - 0.3) < 0.06 and abs(share["away"] - 0.2) < 0.06
    with pytest.raises(ValueError, match="standing_prob"):
        from_dict(CameraShell, {"standing_prob": 1.5})

