"""What ``make textures`` takes from each Debian package (:data:`PACKAGES`) and how it reads it.

Each package's images are read straight from its own archives (a jar, a furniture library, a
pk3: all zip files) inside the downloaded ``.deb`` (``dpkg-deb``), with their licence and
copyright holders from the package's ``copyright`` file, as :class:`Candidate` images for
:func:`synth.textures.select`.
"""
from __future__ import annotations

import fnmatch
import re
import subprocess
import tarfile
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Iterator

#: the Debian packages ``make textures`` downloads (``apt-get download``), in this order
PACKAGES = ("sweethome3d", "sweethome3d-furniture", "ufoai-textures")

# -- what is taken from each package ----------------------------------------------------------

#: Sweet Home 3D's default texture catalog: the entries of category Floor (GPL-2+)
SH3D_JAR = "usr/share/sweethome3d/sweethome3d.jar"
SH3D_CATALOG = "com/eteks/sweethome3d/io/DefaultTexturesCatalog.properties"

#: material photos of the furniture libraries of sweethome3d-furniture, by library (the
#: folder the package's copyright file names) and path inside its .sh3f zip; one copy each
SH3F_DIR = "usr/share/sweethome3d/furniture"
SH3F_PICKS = {
    "BlendSwap-CC-0": (
        "blendswap-cc-0/antiqueChair/cherry.jpg", "blendswap-cc-0/bedWithTexture/wood10.jpg",
        "blendswap-cc-0/bookcase/wood11.jpg", "blendswap-cc-0/table/Wood_013_COLOR.jpg",
        "blendswap-cc-0/deckChair/BEuropean_Beech.jpg", "blendswap-cc-0/drawersCabinet/american_oak.jpg",
        "blendswap-cc-0/drawersCabinet/marble_14.jpg", "blendswap-cc-0/oakChair/oak.jpg",
        "blendswap-cc-0/televisionCabinet/wood9.jpg"),
    "BlendSwap-CC-BY": (
        "blendswap-cc-by/wardrobe/Wood1.jpg", "blendswap-cc-by/kitchenChair/Wood_plancks_003_COLOR.jpg",
        "blendswap-cc-by/fountain/white-marble.jpg", "blendswap-cc-by/chair_deck/wood5.jpg",
        "blendswap-cc-by/workbench/beech.jpg"),
    "KatorLegaz": ("katorlegaz/oriental-rug/rug.jpg", "katorlegaz/bathmat/bathmat.jpg"),
    "Scopia": (
        "scopia/aquarium/granite.jpg", "scopia/bathroom_vanity/marble_public_dom_clair.jpg",
        "scopia/coffee-table2/little_stones.jpg", "scopia/contemp_living_room/big_brown_wood_tile.jpg",
        "scopia/dining_room/butcherblock_tileable.jpg", "scopia/doll-house/oak-brown-parquet_little.jpg",
        "scopia/doormat/texturedoormat.jpeg", "scopia/swimming-pool/swimming-pool-tiles.jpg",
        "scopia/stoneGrillDevice/textureStone.jpg", "scopia/round-table/oaktexture.jpg",
        "scopia/wood_bank/madera_pino.jpg", "scopia/silla_teca/teca_tileable.jpg",
        "scopia/wooden_office_alder_table/alder_tileable.jpg",
        "scopia/wooden_office_pear_table/pear_wood.jpg", "scopia/frame1/burlwood2_tileable.jpg"),
}

#: UFO:AI's texture pk3: floor-like diffuse maps by name (normal/gloss/specular maps excluded)
UFOAI_PK3 = "usr/share/games/ufoai/base/0textures.pk3"
UFOAI_INCLUDE = re.compile(
    r"^textures/(tex_buildings/(carpet|concrete|floor|tile|wizwood|woodceiling)"
    r"|tex_ctp1/(concrete|marble|tiles|wood)|tex_furniture/jap_carpet|tex_material/(s_)?wood"
    r"|tex_mattn/(concrete|floor|stone|wood)|tex_misc/laminate|tex_nature/(stone|tile_teracota|wood_chips)"
    r"|tex_trak/trak4_concrete)[^/]*\.(png|jpe?g|tga)$")
UFOAI_MAPS = re.compile(r"_(nm|gm|sm|rm|hm|s|h|n|glow|bump|spec)\.[a-z]+$")
#: picked out by eye: sci-fi or painted, blood, walls, signs, tree rings, shutters, doors
UFOAI_EXCLUDE = frozenset(f"textures/{p}" for p in (
    "tex_buildings/concrete012.png", "tex_buildings/concrete013.png", "tex_buildings/concrete019.png",
    "tex_buildings/concrete021.png", "tex_buildings/floor031.jpg", "tex_mattn/carpet001.png",
    "tex_mattn/concrete004.jpg", "tex_mattn/floor002.jpg", "tex_mattn/wood003.jpg",
    "tex_mattn/wood013.jpg", "tex_mattn/wood014.jpg", "tex_mattn/wood021.jpg", "tex_mattn/wood026.png"))
UFOAI_COPYRIGHT_PREFIX = "base/"

#: words of a file name -> the kind of floor (first match wins)
KINDS = (("parquet", "parquet"), ("laminate", "laminate"), ("rug", "rug"), ("carpet", "carpet"),
         ("mat", "carpet"), ("tile", "tiles"), ("concrete", "concrete"), ("marble", "stone"),
         ("granite", "stone"), ("stone", "stone"), ("pebble", "stone"), ("paving", "stone"),
         ("grass", "grass"), ("wood", "wood"), ("oak", "wood"), ("beech", "wood"),
         ("cherry", "wood"), ("pine", "wood"), ("pino", "wood"), ("teca", "wood"),
         ("alder", "wood"), ("pear", "wood"), ("butcherblock", "wood"))



@dataclass(frozen=True)
class Candidate:
    """One image offered by a package: ``name`` (the output stem), its encoded ``data``,
    ``package`` / ``version``, ``original`` (path in the package, ``ARCHIVE!MEMBER`` inside a
    zip), ``licence`` and ``copyright`` (holders) and ``kind``."""
    name: str
    data: bytes
    package: str
    original: str
    licence: str
    copyright: str = ""
    version: str = ""
    kind: str = "floor"


def kind_of(name: str) -> str:
    """The kind of floor a file name (its last part) says (``floor`` when it says none)."""
    low = name.replace("\\", "/").rsplit("/", 1)[-1].lower().replace("tileable", "")
    return next((k for word, k in KINDS if word in low), "floor")


def parse_copyright(text: str) -> list[tuple[list[str], str, str]]:
    """A machine-readable Debian copyright file -> (file patterns, copyright, licence) per
    ``Files:`` paragraph, in order (the last match wins, as DEP-5 says)."""
    out = []
    for para in re.split(r"\n\s*\n", text):
        fields: dict[str, list[str]] = {}
        key = None
        for line in para.splitlines():
            if line[:1] in (" ", "\t") and key:
                fields[key].append(line.strip())
            elif ":" in line:
                key, value = line.split(":", 1)
                key = key.strip().lower()
                fields[key] = [value.strip()] if value.strip() else []
        if "files" in fields and "license" in fields:
            pats = [p for line in fields["files"] for p in line.split()]
            holders = "; ".join(x for x in fields.get("copyright", []) if x and x != ".")
            out.append((pats, holders, fields["license"][0] if fields["license"] else ""))
    return out


def licence_of(path: str, paragraphs) -> tuple[str, str]:
    """(licence, copyright holders) of ``path`` under the parsed copyright ``paragraphs``."""
    found = ("", "")
    for pats, holders, lic in paragraphs:
        if any(fnmatch.fnmatchcase(path, p) for p in pats):
            found = (lic, holders)
    if not found[0]:
        raise ValueError(f"the copyright file gives no licence for {path}")
    return found


def unpack_deb(deb: Path, members: Iterable[str], dest: Path) -> dict[str, Path]:
    """Extract ``members`` (paths without ``./``) of a .deb's data into ``dest`` with
    ``dpkg-deb --fsys-tarfile``, streaming; {member: extracted path}. Missing ones raise."""
    want = set(members)
    found: dict[str, Path] = {}
    proc = subprocess.Popen(["dpkg-deb", "--fsys-tarfile", str(deb)], stdout=subprocess.PIPE)
    try:
        with tarfile.open(fileobj=proc.stdout, mode="r|") as tar:
            for info in tar:
                name = info.name.removeprefix("./")
                if name in want and info.isfile():
                    target = dest / name
                    target.parent.mkdir(parents=True, exist_ok=True)
                    with tar.extractfile(info) as src, open(target, "wb") as dst:
                        while chunk := src.read(1 << 20):
                            dst.write(chunk)
                    found[name] = target
    finally:
        proc.stdout.close()
        if proc.wait() != 0 and len(found) < len(want):
            raise ValueError(f"dpkg-deb could not read {deb}")
    missing = sorted(want - set(found))
    if missing:
        raise ValueError(f"{deb.name} lacks {missing}")
    return found


def deb_version(deb: Path) -> str:
    """The ``Version`` field of a .deb (``dpkg-deb -f``; CalledProcessError when it fails)."""
    return subprocess.run(["dpkg-deb", "-f", str(deb), "Version"], check=True,
                          capture_output=True, text=True).stdout.strip()


def find_deb(folder: Path, package: str) -> Path:
    """The downloaded ``PACKAGE_*.deb`` in ``folder`` (the last by name); FileNotFoundError when none."""
    debs = sorted(folder.glob(f"{package}_*.deb"))
    if not debs:
        raise FileNotFoundError(f"no {package}_*.deb in {folder} (make textures downloads it "
                                f"with apt-get download {package})")
    return debs[-1]


def catalog_floors(properties: str) -> list[tuple[str, str]]:
    """(image path in the jar, name) of the ``category#N=Floor`` entries of a Sweet Home 3D
    texture catalog (a Java properties file)."""
    entries: dict[str, dict[str, str]] = {}
    for line in properties.splitlines():
        m = re.match(r"\s*(name|category|image)#(\d+)\s*=\s*(.*?)\s*$", line)
        if m:
            entries.setdefault(m.group(2), {})[m.group(1)] = m.group(3)
    return [(e["image"].lstrip("/"), e.get("name", "")) for _, e in sorted(entries.items(), key=lambda kv: int(kv[0]))
            if e.get("category") == "Floor" and "image" in e]


def _stem(path: str) -> str:
    return re.sub(r"[^A-Za-z0-9_-]+", "-", Path(path).stem)


def package_candidates(package: str, deb: Path, work: Path) -> Iterator[Candidate]:
    """The floor-photo candidates of one downloaded package (see :data:`PACKAGES`), its archives
    unpacked into ``work``; ValueError for an unknown package, a missing member or licence."""
    doc = f"usr/share/doc/{package}/copyright"
    version = deb_version(deb)
    if package == "sweethome3d":
        got = unpack_deb(deb, [SH3D_JAR, doc], work)
        paras = parse_copyright(got[doc].read_text(errors="replace"))
        lic, holders = licence_of("sweethome3d.jar", paras)
        with zipfile.ZipFile(got[SH3D_JAR]) as z:
            for member, title in catalog_floors(z.read(SH3D_CATALOG).decode("latin-1")):
                yield Candidate(f"sh3d_{_stem(member)}", z.read(member), package,
                                f"{SH3D_JAR}!{member}", lic, holders, version, kind_of(f"{title} {Path(member).name}"))
    elif package == "sweethome3d-furniture":
        libs = {lib: f"{SH3F_DIR}/{lib}.sh3f" for lib in SH3F_PICKS}
        got = unpack_deb(deb, [*libs.values(), doc], work)
        paras = parse_copyright(got[doc].read_text(errors="replace"))
        for lib, members in SH3F_PICKS.items():
            lic, holders = licence_of(f"{lib}/x", paras)
            with zipfile.ZipFile(got[libs[lib]]) as z:
                for member in members:
                    folder = Path(member).parent.name
                    yield Candidate(f"sh3f_{_stem(folder)}_{_stem(member)}", z.read(member), package,
                                    f"{libs[lib]}!{member}", lic, holders, version, kind_of(member))
    elif package == "ufoai-textures":
        got = unpack_deb(deb, [UFOAI_PK3, doc], work)
        paras = parse_copyright(got[doc].read_text(errors="replace"))
        with zipfile.ZipFile(got[UFOAI_PK3]) as z:
            for member in sorted(z.namelist()):
                if not UFOAI_INCLUDE.match(member) or UFOAI_MAPS.search(member) or member in UFOAI_EXCLUDE:
                    continue
                lic, holders = licence_of(UFOAI_COPYRIGHT_PREFIX + member, paras)
                folder = Path(member).parent.name.removeprefix("tex_")
                yield Candidate(f"ufoai_{folder}_{_stem(member)}", z.read(member), package,
                                f"{UFOAI_PK3}!{member}", lic, holders, version, kind_of(member))
    else:
        raise ValueError(f"unknown texture package {package}; known: {list(PACKAGES)}")
