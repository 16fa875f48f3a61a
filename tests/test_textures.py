"""synth.textures: the floor photos of `make textures` (selection, split, SOURCES.json), on small
images made here and on fake .deb files built with dpkg-deb (no network)."""
import io
import json
import shutil
import subprocess
import zipfile

import numpy as np
import pytest
from PIL import Image

from synth import texture_debs as packages
from synth import textures as tx

ARGS = tx.TexturesArgs(debs="unused")


def _png(a: np.ndarray) -> bytes:
    buf = io.BytesIO()
    Image.fromarray(a).save(buf, "PNG")
    return buf.getvalue()


def _photo(seed: int, w: int = 160, h: int = 160) -> np.ndarray:
    """A noisy, textured RGB image: what a photo of a floor looks like to the checks."""
    rng = np.random.default_rng(seed)
    base = rng.uniform(40, 200, 3)
    blobs = np.kron(rng.normal(0, 25, (h // 8 + 1, w // 8 + 1, 3)), np.ones((8, 8, 1)))[:h, :w]
    return np.clip(base + blobs + rng.normal(0, 8, (h, w, 3)), 0, 255).astype(np.uint8)


def _cand(name, data, kind="wood", licence="GPL-2+"):
    return packages.Candidate(name, data, "pkg", f"a.zip!{name}.png", licence, "someone", "1.0", kind)


def test_tiny_flat_synthetic_undecodable_and_cut_outs_are_rejected_with_reasons():
    checker = (np.indices((200, 200)).sum(0) // 20 % 2 * 200 + 20).astype(np.uint8)
    round_rug = np.dstack([_photo(5, 200, 200), np.full((200, 200), 255, np.uint8)])
    yy, xx = np.mgrid[:200, :200]
    round_rug[..., 3][(yy - 100) ** 2 + (xx - 100) ** 2 > 95 ** 2] = 0
    cands = [_cand("good", _png(_photo(1))),
             _cand("tiny", _png(_photo(2, 100, 90))),
             _cand("flat", _png(np.full((160, 160, 3), 128, np.uint8))),
             _cand("checker", _png(np.dstack([checker] * 3))),
             _cand("strip", _png(_photo(3, 640, 160))),
             _cand("broken", b"\x89PNG\r\n\x1a\n not really a png"),
             _cand("round_rug", _png(round_rug))]
    res = tx.select(cands, ARGS)
    assert [f["file"].split("/")[-1] for f in res.files] == ["good.jpg"]
    why = {r["original"].split("!")[1]: r["reason"] for r in res.rejected}
    assert why["tiny.png"].startswith("tiny: 100x90 px")
    assert why["flat.png"].startswith("flat: grey-level spread 0.0")
    assert why["checker.png"].startswith("synthetic: 2 distinct colours")
    assert why["strip.png"].startswith("strip: 640x160 px")
    assert why["broken.png"].startswith("undecodable:")
    assert why["round_rug.png"].startswith("transparent:")
    assert all(r["package"] == "pkg" for r in res.rejected)


def test_a_rugs_transparent_fringe_is_cropped_off():
    a = np.dstack([_photo(7, 300, 200), np.full((200, 300), 255, np.uint8)])
    a[:, :12, 3] = 0                      # fringe at both ends
    a[::3, -10:, 3] = 0
    res = tx.select([_cand("rug", _png(a), kind="rug")], ARGS)
    assert len(res.files) == 1, res.rejected
    w, h = res.files[0]["size"]
    assert w <= 300 - 12 - 10 and h <= 200
    assert w >= 250                       # cropped, not gutted


def test_split_is_deterministic_disjoint_by_kind_and_near_18_percent():
    cands = [_cand(f"wood{i:02d}", _png(_photo(100 + i))) for i in range(40)]
    cands += [_cand(f"tile{i:02d}", _png(_photo(200 + i)), kind="tiles") for i in range(10)]
    a = tx.select(cands, ARGS)
    b = tx.select(list(reversed(cands)), ARGS)
    split_a = {f["file"] for f in a.files}
    assert split_a == {f["file"] for f in b.files}         # input order does not matter
    train = {f["file"].split("/")[1] for f in a.files if f["split"] == "train"}
    held = {f["file"].split("/")[1] for f in a.files if f["split"] == "heldout"}
    assert not train & held and len(train | held) == 50
    held_kinds = [f["kind"] for f in a.files if f["split"] == "heldout"]
    assert held_kinds.count("wood") == round(0.18 * 40) and held_kinds.count("tiles") == 2
    # the held-out ones are those with the smallest SHA-1 of their name within each kind
    woods = sorted((tx.hash_fraction(f"wood{i:02d}"), f"wood{i:02d}.jpg") for i in range(40))
    assert {n for _, n in woods[:7]} == {n for n in held if n.startswith("wood")}
    assert all(f["file"].startswith(f["split"] + "/") for f in a.files)
    # a kind of three or more groups always has one held out; one of two keeps both for training
    few = tx.assign_splits({"a": "x", "b": "x", "c": "x", "d": "y", "e": "y"}, 0.1)
    assert sorted(few[k] for k in "abc") == ["heldout", "train", "train"]
    assert few["d"] == few["e"] == "train"


def test_exact_duplicates_are_dropped_and_near_duplicates_share_a_split():
    base = _photo(11)
    darker = np.clip(base.astype(int) - 6, 0, 255).astype(np.uint8)
    cands = [_cand(f"w{i}", _png(_photo(300 + i))) for i in range(12)]
    cands += [_cand("orig", _png(base)), _cand("copy", _png(base)), _cand("dark", _png(darker))]
    res = tx.select(cands, ARGS)
    rows = {f["file"].split("/")[1]: f for f in res.files}
    assert "copy.jpg" not in rows
    assert [r["reason"] for r in res.rejected] == ["duplicate of a.zip!orig.png"]
    assert rows["orig.jpg"]["group"] == rows["dark.jpg"]["group"] == "dark"
    assert rows["orig.jpg"]["split"] == rows["dark.jpg"]["split"]
    assert rows["w0.jpg"]["group"] == "w0"


def test_write_shrinks_large_images_and_lists_every_file_in_sources_json(tmp_path):
    cands = [_cand("big", _png(_photo(21, 1500, 700)), licence="CC-BY-3.0"),
             _cand("small", _png(_photo(22))), _cand("bad", b"nope")]
    cands += [_cand(f"x{i}", _png(_photo(400 + i))) for i in range(8)]
    out = tmp_path / "textures"
    doc = tx.write(tx.select(cands, ARGS), out, {"packages": {"pkg": {"version": "1.0"}}})
    on_disk = json.loads((out / "SOURCES.json").read_text())
    assert on_disk == json.loads(json.dumps(doc))
    files = {r["file"] for r in on_disk["files"]}
    assert files == {str(p.relative_to(out)) for p in out.glob("*/*.jpg")}
    assert on_disk["counts"]["train"] + on_disk["counts"]["heldout"] == 10 == len(files)
    assert on_disk["counts"]["heldout"] >= 1
    big = next(r for r in on_disk["files"] if r["file"].endswith("/big.jpg"))
    assert big["size"] == [1024, 478] and Image.open(out / big["file"]).size == (1024, 478)
    assert big["licence"] == "CC-BY-3.0" and big["original"] == "a.zip!big.png" and big["package"] == "pkg"
    assert {"split", "group", "version", "copyright", "kind"} <= set(big)
    assert on_disk["rejected"][0]["original"] == "a.zip!bad.png"
    # a re-run replaces its own folder; a folder it did not write is refused
    tx.write(tx.select(cands[:2], ARGS), out)
    assert len(list(out.glob("*/*.jpg"))) == 2
    foreign = tmp_path / "mine"
    foreign.mkdir()
    (foreign / "keep.txt").write_text("x")
    with pytest.raises(ValueError, match="refusing to replace"):
        tx.write(tx.select(cands[:2], ARGS), foreign)
    assert (foreign / "keep.txt").is_file()


COPYRIGHT = """Format: https://www.debian.org/doc/packaging-manuals/copyright-format/1.0/
Upstream-Name: Game

Files: *
Copyright: 2002-2014, The Team
License: GPL-2+

Files:
 base/textures/tex_a/wood001.png
 base/textures/tex_a/wood001_nm.png
 base/textures/tex_b/*
Copyright:
 Alice
 Bob
License: CC-BY-3.0

License: GPL-2+
 On Debian systems the full text: /usr/share/common-licenses/GPL-2.

License: CC-BY-3.0
 Attribution 3.0 Unported: you may share and adapt.
"""


def test_the_licence_of_a_file_comes_from_the_last_matching_copyright_paragraph():
    paras = packages.parse_copyright(COPYRIGHT)
    assert packages.licence_of("base/textures/tex_a/wood001.png", paras) == ("CC-BY-3.0", "Alice; Bob")
    assert packages.licence_of("base/textures/tex_b/deep/x.jpg", paras) == ("CC-BY-3.0", "Alice; Bob")
    assert packages.licence_of("base/textures/tex_a/wood002.png", paras) == ("GPL-2+", "2002-2014, The Team")
    with pytest.raises(ValueError, match="no licence"):
        packages.licence_of("x", packages.parse_copyright("Files: debian/*\nCopyright: me\nLicense: MIT\n"))


def test_sweet_home_3d_catalog_floors_and_kinds():
    props = ("# comment\nid=x\nname#1=Wooden floor\ncategory#1=Floor\nimage#1=/t/woodenFloor.jpg\n"
             "name#2=Blue sky\ncategory#2=Sky\nimage#2=/t/blueSky.jpg\n"
             "name#10=Red tiles\ncategory#10=Floor\nimage#10=/t/redTiles.jpg\n")
    assert packages.catalog_floors(props) == [("t/woodenFloor.jpg", "Wooden floor"), ("t/redTiles.jpg", "Red tiles")]
    assert packages.kind_of("textures/tex_mattn/wood001.jpg") == "wood"     # not 'mat' of the folder
    assert packages.kind_of("scopia/silla_teca/teca_tileable.jpg") == "wood"
    assert packages.kind_of("katorlegaz/bathmat/bathmat.jpg") == "carpet"
    assert packages.kind_of("tex_buildings/floor012.jpg") == "floor"


def _deb(tmp, package, files: dict) -> None:
    """Build PACKAGE_1.0_all.deb in ``tmp`` holding ``files`` ({path: bytes})."""
    root = tmp / f"root_{package}"
    for path, data in files.items():
        (root / path).parent.mkdir(parents=True, exist_ok=True)
        (root / path).write_bytes(data)
    (root / "DEBIAN").mkdir(parents=True)
    (root / "DEBIAN/control").write_text(f"Package: {package}\nVersion: 1.0\nArchitecture: all\n"
                                         f"Maintainer: t <t@t>\nDescription: test\n")
    subprocess.run(["dpkg-deb", "-Zgzip", "--root-owner-group", "--build", str(root),
                    str(tmp / f"{package}_1.0_all.deb")], check=True, capture_output=True)


def _zip(members: dict) -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as z:
        for name, data in members.items():
            z.writestr(name, data)
    return buf.getvalue()


@pytest.mark.skipif(shutil.which("dpkg-deb") is None, reason="dpkg-deb is not installed")
def test_the_command_on_fake_packages(tmp_path):
    seed = iter(range(1000, 2000))
    debs = tmp_path / "debs"
    debs.mkdir()
    props = "name#1=Wooden floor\ncategory#1=Floor\nimage#1=/t/wood.jpg\nname#2=Sky\ncategory#2=Sky\nimage#2=/t/sky.jpg\n"
    _deb(debs, "sweethome3d", {
        packages.SH3D_JAR: _zip({packages.SH3D_CATALOG: props, "t/wood.jpg": _png(_photo(next(seed))),
                           "t/sky.jpg": _png(_photo(next(seed)))}),
        "usr/share/doc/sweethome3d/copyright": b"Files: *\nCopyright: eTeks\nLicense: GPL-2+\n"})
    libs = {f"{packages.SH3F_DIR}/{lib}.sh3f": _zip({m: _png(_photo(next(seed))) for m in members})
            for lib, members in packages.SH3F_PICKS.items()}
    furniture_copyright = "\n\n".join(f"Files: {lib}/*\nCopyright: {lib} authors\nLicense: CC0"
                                      for lib in packages.SH3F_PICKS)
    _deb(debs, "sweethome3d-furniture",
         {**libs, "usr/share/doc/sweethome3d-furniture/copyright": furniture_copyright.encode()})
    pk3 = {"textures/tex_mattn/wood001.jpg": _png(_photo(next(seed))),
           "textures/tex_mattn/wood001_nm.jpg": _png(_photo(next(seed))),     # a normal map
           "textures/tex_mattn/wood003.jpg": _png(_photo(next(seed))),        # excluded by eye
           "textures/tex_buildings/carpet001.png": _png(_photo(next(seed))),
           "textures/tex_buildings/floor001.png": _png(np.full((256, 256, 3), 90, np.uint8)),
           "textures/tex_nature/tree001.png": _png(_photo(next(seed)))}      # not a floor
    _deb(debs, "ufoai-textures", {packages.UFOAI_PK3: _zip(pk3), "usr/share/doc/ufoai-textures/copyright": (
        b"Files: *\nCopyright: UFO team\nLicense: GPL-2+\n\n"
        b"Files:\n base/textures/tex_buildings/carpet001.png\nCopyright:\n Carol\nLicense: CC-BY-SA-3.0\n")})
    out = tmp_path / "textures"
    tx.main([f"debs={debs}", f"out={out}"])
    doc = json.loads((out / "SOURCES.json").read_text())
    originals = {r["original"].split("!")[1]: r for r in doc["files"]}
    n_picks = sum(len(m) for m in packages.SH3F_PICKS.values())
    assert len(doc["files"]) == 1 + n_picks + 2
    assert "t/sky.jpg" not in originals and "textures/tex_mattn/wood001_nm.jpg" not in originals
    assert "textures/tex_mattn/wood003.jpg" not in originals and "textures/tex_nature/tree001.png" not in originals
    assert originals["textures/tex_buildings/carpet001.png"]["licence"] == "CC-BY-SA-3.0"
    assert originals["textures/tex_buildings/carpet001.png"]["copyright"] == "Carol"
    assert originals["textures/tex_mattn/wood001.jpg"]["licence"] == "GPL-2+"
    assert originals["t/wood.jpg"]["package"] == "sweethome3d" and originals["t/wood.jpg"]["kind"] == "wood"
    assert {r["licence"] for r in doc["files"] if r["package"] == "sweethome3d-furniture"} == {"CC0"}
    assert doc["packages"]["ufoai-textures"]["version"] == "1.0"
    assert [r["reason"].split(":")[0] for r in doc["rejected"]] == ["flat"]
    assert doc["counts"]["heldout"] >= 3 and doc["counts"]["train"] > doc["counts"]["heldout"]
    assert len(list(out.glob("train/*.jpg"))) == doc["counts"]["train"]


def test_a_missing_package_names_the_download():
    with pytest.raises(SystemExit) as e:
        tx.main(["debs=/nonexistent-folder"])
    assert e.value.code == 2
