"""Floor photos from Debian's free texture sets: ``python -m synth.textures debs=DIR out=cache/textures``.

``make textures`` downloads the packages of :data:`PACKAGES` with ``apt-get download`` into a
temporary folder and runs this command on it. Only floor-like photographs are kept (wood,
parquet, laminate, tiles, carpets and rugs, concrete, stone; see docs/textures.md), each

* read from the package's own archive (a jar, a furniture library, a pk3: all zip files),
* rejected with a reason when it does not decode, is tiny (short side below ``min_px``), is a
  strip (long/short side above ``max_aspect``), has transparent pixels, is flat or synthetic
  looking (grey-level spread below ``min_std`` or fewer than ``min_colours`` colours), or is a
  pixel-exact duplicate of one kept before it,
* shrunk to at most ``max_px`` on its long side and written as JPEG to ``OUT/train/`` or
  ``OUT/heldout/``.

The split is deterministic and by group: a group is a set of near-identical images (8x8
average hash within ``near_bits`` bits, e.g. one tile in three dirt levels) keyed by its
smallest output name, so no variant of a held-out floor is trained on; within each kind
(wood, tiles, carpet, ...) the groups with the smallest SHA-1 of their key are held out,
``heldout`` of them (:func:`assign_splits`).
What each package offers and how it is read: :mod:`synth.texture_debs`.
``OUT/SOURCES.json`` lists every kept file (split, source package and version, path inside
the package, licence and copyright holders from the package's ``copyright`` file, kind, size)
and every rejected one with its reason. ``texture_dir=OUT/train`` then renders on them.
"""
from __future__ import annotations

import hashlib
import io
import shutil
import sys
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable, Optional

import numpy as np
from PIL import Image, ImageOps

from foot.config import from_cli
from foot.errors import cli_errors
from foot.io.atomic import check_writable, replace_folder, write_bytes_atomic, write_json_atomic
from synth.texture_debs import PACKAGES, Candidate, deb_version, find_deb, package_candidates

@dataclass(frozen=True)
class TexturesArgs:
    """debs: folder with the downloaded .deb files of :data:`PACKAGES`; out: the folder to
    write (replaced as a whole); heldout: fraction of each kind's groups held out; min_px:
    shortest side kept (pixels); max_px: long side of the written images (pixels); max_aspect:
    longest strip kept (long / short side);
    min_std: grey-level spread (0-255) below which an image is flat; min_colours: distinct
    colours of its 64x64 thumbnail below which it is synthetic; max_same: fraction of
    identical horizontal neighbours above which it is synthetic (flat fills); near_bits:
    average-hash distance that puts two images in one group; quality: JPEG quality."""
    debs: Optional[str] = None
    out: str = "cache/textures"
    heldout: float = 0.18
    min_px: int = 128
    max_px: int = 1024
    max_aspect: float = 3.0
    min_std: float = 3.0
    min_colours: int = 32
    max_same: float = 0.5
    near_bits: int = 6
    quality: int = 92

    def validate(self) -> None:
        """Raise ValueError for a missing ``debs``, a ``heldout`` outside (0, 1) or bad sizes."""
        if not self.debs:
            raise ValueError("debs=DIR (the downloaded .deb files) is required (make textures runs it)")
        if not 0.0 < self.heldout < 1.0:
            raise ValueError(f"heldout: expected a fraction in (0, 1), got {self.heldout}")
        if self.min_px < 1 or self.max_px < self.min_px:
            raise ValueError(f"need 1 <= min_px <= max_px, got {self.min_px}, {self.max_px}")


@dataclass
class Result:
    """What :func:`select` kept (``files``, SOURCES.json rows with the encoded JPEG under
    ``"_jpeg"``) and rejected (``rejected``: original, package, reason)."""
    files: list = field(default_factory=list)
    rejected: list = field(default_factory=list)


# -- the split ---------------------------------------------------------------------------------

def hash_fraction(key: str) -> float:
    """Where ``key``'s SHA-1 falls in [0, 1): the same on every machine and run."""
    return int(hashlib.sha1(key.encode("utf-8")).hexdigest()[:12], 16) / float(1 << 48)


def assign_splits(keys: dict[str, str], heldout: float) -> dict[str, str]:
    """``{group key: kind}`` -> ``{group key: "train" | "heldout"}``: within each kind the
    groups are ordered by the SHA-1 of their key and the first ``round(heldout * n)`` (at
    least one where a kind has three or more groups) are held out. Deterministic, every kind
    is represented in both splits where it can be, and the held-out share is ``heldout`` up
    to rounding."""
    splits = {}
    by_kind: dict[str, list[str]] = {}
    for key, kind in keys.items():
        by_kind.setdefault(kind, []).append(key)
    for kind, members in by_kind.items():
        members.sort(key=lambda k: (hash_fraction(k), k))
        n_out = round(heldout * len(members))
        if len(members) >= 3:
            n_out = max(1, n_out)
        for i, key in enumerate(members):
            splits[key] = "heldout" if i < n_out else "train"
    return splits


def average_hash(im) -> int:
    """64-bit average hash of a PIL image (8x8 grey thumbnail above its mean)."""
    g = np.asarray(im.convert("L").resize((8, 8), Image.BILINEAR), dtype=np.float64).ravel()
    return int("".join("1" if v > g.mean() else "0" for v in g), 2)


def _groups(hashes: list[int], near_bits: int) -> list[int]:
    """Union-find over images whose average hashes differ in at most ``near_bits`` bits:
    the representative index of each image's group."""
    parent = list(range(len(hashes)))

    def root(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    for i in range(len(hashes)):
        for j in range(i):
            if bin(hashes[i] ^ hashes[j]).count("1") <= near_bits:
                parent[root(i)] = root(j)
    return [root(i) for i in range(len(hashes))]


# -- checks and selection ----------------------------------------------------------------------

def opaque_part(im, tol: float = 0.001, steps: int = 15):
    """``im`` cropped to its opaque part (alpha >= 250 on all but ``tol`` of the pixels):
    the bounding box of the opaque pixels, shrunk by 1 % a side up to ``steps`` times (a
    rug's fringe); None when no such crop exists (a round rug)."""
    if "A" not in im.getbands() and "transparency" not in im.info:
        return im
    rgba = im.convert("RGBA")
    alpha = np.asarray(rgba.getchannel("A")) >= 250
    if not alpha.any():
        return None
    ys, xs = np.nonzero(alpha)
    x0, x1, y0, y1 = xs.min(), xs.max() + 1, ys.min(), ys.max() + 1
    for _ in range(steps + 1):
        if x1 - x0 < 2 or y1 - y0 < 2:
            return None
        if (~alpha[y0:y1, x0:x1]).mean() <= tol:
            return rgba.crop((int(x0), int(y0), int(x1), int(y1))).convert("RGB")
        dx, dy = max(1, (x1 - x0) // 100), max(1, (y1 - y0) // 100)
        x0, x1, y0, y1 = x0 + dx, x1 - dx, y0 + dy, y1 - dy
    return None


def check_photo(im, args: TexturesArgs):
    """(RGB PIL image, None) for a usable floor photo (cropped to its opaque part), else
    (None, why not, in one line)."""
    w, h = im.size
    if min(w, h) < args.min_px:
        return None, f"tiny: {w}x{h} px, the short side is below min_px={args.min_px}"
    opaque = opaque_part(im)
    if opaque is None:
        return None, "transparent: no opaque rectangle covers the image (a cut-out, not a floor)"
    rgb = opaque.convert("RGB")
    w, h = rgb.size
    if min(w, h) < args.min_px:
        return None, f"tiny: {w}x{h} px once cropped to its opaque part, below min_px={args.min_px}"
    if max(w, h) > args.max_aspect * min(w, h):
        return None, f"strip: {w}x{h} px, longer than max_aspect={args.max_aspect:g} times its width"
    grey = np.asarray(rgb.convert("L"), dtype=np.float64)
    if grey.std() < args.min_std:
        return None, f"flat: grey-level spread {grey.std():.1f} is below min_std={args.min_std:g} (not a photo)"
    small = np.asarray(rgb.resize((64, 64), Image.NEAREST))
    colours = len(np.unique(small.reshape(-1, 3), axis=0))
    if colours < args.min_colours:
        return None, f"synthetic: {colours} distinct colours, below min_colours={args.min_colours} (not a photo)"
    a = np.asarray(rgb, dtype=np.int16)
    same = float((np.abs(np.diff(a, axis=1)).sum(-1) == 0).mean())
    if same > args.max_same:
        return None, (f"synthetic: {100 * same:.0f} % of neighbouring pixels are identical, above "
                      f"max_same={args.max_same:g} (flat fills, not a photo)")
    return rgb, None


def decode(data: bytes):
    """A fully decoded PIL image of ``data`` (EXIF orientation applied); ValueError if not."""
    try:
        im = Image.open(io.BytesIO(data))
        im.load()
        return ImageOps.exif_transpose(im)
    except Exception as e:  # Pillow raises many types for broken files
        raise ValueError(f"undecodable: {type(e).__name__}: {e}") from None


def select(candidates: Iterable[Candidate], args: TexturesArgs) -> Result:
    """Check, de-duplicate, shrink, encode and split the candidates (see the module doc)."""
    result, kept, seen, names = Result(), [], {}, set()
    for c in candidates:
        try:
            rgb, reason = check_photo(decode(c.data), args)
        except ValueError as e:
            reason = str(e)
        if reason is None:
            digest = hashlib.sha1(rgb.tobytes() + repr(rgb.size).encode()).hexdigest()
            if digest in seen:
                reason = f"duplicate of {seen[digest]}"
        if reason is not None:
            result.rejected.append({"original": c.original, "package": c.package, "reason": reason})
            continue
        seen[digest] = c.original
        name = c.name
        for k in range(2, 1000):
            if name not in names:
                break
            name = f"{c.name}_{k}"
        names.add(name)
        if max(rgb.size) > args.max_px:
            s = args.max_px / max(rgb.size)
            rgb = rgb.resize((max(1, round(rgb.width * s)), max(1, round(rgb.height * s))), Image.LANCZOS)
        buf = io.BytesIO()
        rgb.save(buf, "JPEG", quality=args.quality)
        kept.append((name, c, rgb.size, average_hash(rgb), buf.getvalue()))
    reps = _groups([k[3] for k in kept], args.near_bits)
    group_key: dict[int, str] = {}
    for (name, *_), r in zip(kept, reps):
        group_key[r] = min(group_key.get(r, name), name)
    kinds = {name: c.kind for name, c, *_ in kept}
    splits = assign_splits({key: kinds[key] for key in group_key.values()}, args.heldout)
    for (name, c, size, _, jpeg), r in zip(kept, reps):
        split = splits[group_key[r]]
        result.files.append({
            "file": f"{split}/{name}.jpg", "split": split, "group": group_key[r],
            "package": c.package, "version": c.version, "original": c.original,
            "licence": c.licence, "copyright": c.copyright, "kind": c.kind,
            "size": list(size), "_jpeg": jpeg})
    return result


def write(result: Result, out, extra: Optional[dict] = None) -> dict:
    """Write the kept images under ``out/train`` / ``out/heldout`` and ``out/SOURCES.json``
    into a fresh folder that then replaces ``out`` whole; the SOURCES.json dict. ValueError
    when ``out`` holds files and no SOURCES.json (not this command's)."""
    out = Path(out)
    if out.exists() and any(out.iterdir()) and not (out / "SOURCES.json").is_file():
        raise ValueError(f"refusing to replace {out}: it is not empty and has no SOURCES.json "
                         f"(not written by synth.textures)")
    stage = out.with_name(f".{out.name}.new")
    if stage.exists():
        shutil.rmtree(stage)
    (stage / "train").mkdir(parents=True)
    (stage / "heldout").mkdir()
    rows = []
    for row in result.files:
        row = dict(row)
        write_bytes_atomic(stage / row["file"], row.pop("_jpeg"))
        rows.append(row)
    counts = {s: sum(r["split"] == s for r in rows) for s in ("train", "heldout")}
    doc = {**(extra or {}), "counts": counts, "files": rows, "rejected": result.rejected}
    write_json_atomic(stage / "SOURCES.json", doc)
    replace_folder(stage, out)
    return doc


# -- the command ------------------------------------------------------------------------------

def run_textures(args: TexturesArgs) -> dict:
    """The whole command: read every package of ``args.debs``, select, write; the SOURCES.json
    dict. FileNotFoundError when a package's .deb is missing, ValueError for an unreadable one."""
    folder = Path(args.debs).expanduser()
    check_writable(Path(args.out).parent)
    debs = {p: find_deb(folder, p) for p in PACKAGES}
    with tempfile.TemporaryDirectory(prefix="textures-") as tmp:
        candidates = (c for p in PACKAGES for c in package_candidates(p, debs[p], Path(tmp) / p))
        result = select(candidates, args)
    extra = {"note": "floor photos extracted by python -m synth.textures (make textures); see docs/textures.md",
             "packages": {p: {"deb": d.name, "version": deb_version(d)} for p, d in debs.items()},
             "heldout": args.heldout}
    return write(result, Path(args.out), extra)


USAGE = """usage: python -m synth.textures debs=DIR [out=cache/textures] [heldout=0.18] [max_px=1024]

Floor photos (wood, parquet, laminate, tiles, carpets, rugs, concrete, stone) from the Debian
packages sweethome3d, sweethome3d-furniture and ufoai-textures downloaded into DIR (make
textures does the download): OUT/train/*.jpg, OUT/heldout/*.jpg and OUT/SOURCES.json (source,
licence and split of every file, and why each rejected one was left out). Render on them
with python -m synth.dataset texture_dir=OUT/train."""


def main(argv: list[str] | None = None) -> None:
    """``python -m synth.textures debs=DIR [out=cache/textures] [KEY=VALUE ...]``."""
    with cli_errors():
        args = from_cli(TexturesArgs, sys.argv[1:] if argv is None else argv, USAGE)
        doc = run_textures(args)
    kinds: dict[str, int] = {}
    for row in doc["files"]:
        kinds[row["kind"]] = kinds.get(row["kind"], 0) + 1
    print(f"{args.out}: {doc['counts']['train']} train + {doc['counts']['heldout']} held-out floor "
          f"photos ({', '.join(f'{n} {k}' for k, n in sorted(kinds.items()))}); "
          f"{len(doc['rejected'])} rejected (reasons in SOURCES.json)")


if __name__ == "__main__":
    main()
