"""Calibration of reconstruct.measure_fuse on the measurement benchmark's records (mm).

For each measurement: which source (a method or the mean of two) is most accurate once its
median bias on the benchmark is taken off, judged leave-one-scan-out (the bias from the other
scan's scenes, the error on this scan's); the bias to take off; and the error bar's FLOOR and
SCALE (``hypot(FLOOR, SCALE * spread of the methods)``): for each of a few SCALEs the FLOOR
that puts 68 % of the leave-one-scan-out errors within one bar, and of those the SCALE whose
bars give the errors the least Gaussian negative log-likelihood (sharp bars, but not so sharp
that the errors where the methods disagree fall far outside them; the sharpest bars with 68 %
inside, the rule before 2026-12-25, left a 20 mm length error under a 3 mm bar).
"""
from __future__ import annotations

import numpy as np

CANDIDATES = (("o",), ("sfm",), ("sfm+o",), ("o", "sfm"))
MIN_FLOOR = 1.0  # mm: no bar is sharper than this (the true meshes' own detail)
SCALES = (0.25, 0.5, 1.0, 2.0)  # never 0: a disagreement of the methods always widens the bar
PAIR_GAIN = 0.8  # a mean of two is taken only when it cuts the single best's error by 20 %
COVER = 0.68


def runs(rows: list[dict], inputs: str, complete: bool = True) -> list[dict]:
    """One item per (scene, cameras) of ``inputs``: scan, {method: {key: value}}, {key: truth};
    ``complete``: only runs where every method's mesh was measured."""
    out: dict = {}
    for r in rows:
        if r["inputs"] != inputs or r["method"] == "fused":
            continue
        item = out.setdefault((r["scene"], r["cameras"]), {"scan": "_".join(r["scene"].split("_")[:2]),
                                                           "values": {}, "truth": {}})
        item["values"].setdefault(r["method"], {})[r["key"]] = r["value"]
        item["truth"][r["key"]] = r["truth"]
    return [v for v in out.values() if len(v["values"]) == 3 or not complete]


def _errors(items, key, cand) -> np.ndarray:
    return np.array([np.mean([it["values"][m][key] for m in cand]) - it["truth"][key] for it in items])


def _spreads(items, key) -> np.ndarray:
    """measure_fuse.spread: the std of FOCUS-O's and FOCUS-SfM's values."""
    return np.array([np.std([it["values"]["o"][key], it["values"]["sfm"][key]]) for it in items])


def unchecked(rows: list[dict], keys, inputs: str) -> dict:
    """{key: RMS error (mm) of FOCUS-SfM over every run}: the spread assumed without FOCUS-O."""
    items = [it for it in runs(rows, inputs, complete=False) if "sfm" in it["values"]]
    return {k: float(np.sqrt(np.mean(_errors(items, k, ("sfm",)) ** 2))) for k in keys}


def loso(items, key, cand) -> np.ndarray:
    """Errors (mm) with the bias from the other scans' runs taken off, leave-one-scan-out."""
    err, scans = _errors(items, key, cand), np.array([it["scan"] for it in items])
    out = np.empty_like(err)
    for s in set(scans):
        rest = err[scans != s]
        out[scans == s] = err[scans == s] - (np.median(rest) if len(rest) else 0.0)
    return out


def _best_source(items, key) -> tuple:
    """The candidate of least leave-one-scan-out RMS error; a pair only when it is
    ``PAIR_GAIN`` times the best single method's or better (few runs: the simpler source)."""
    rms = {c: float(np.sqrt(np.mean(loso(items, key, c) ** 2))) for c in CANDIDATES}
    single = min((c for c in rms if len(c) == 1), key=rms.get)
    pair = min((c for c in rms if len(c) > 1), key=rms.get)
    return pair if rms[pair] < PAIR_GAIN * rms[single] else single


def floor_for(err: np.ndarray, spread: np.ndarray, scale: float) -> float:
    """The smallest FLOOR (mm) with ``COVER`` of ``|err|`` within ``hypot(FLOOR, scale * spread)``."""
    need = np.sqrt(np.maximum(err ** 2 - (scale * spread) ** 2, 0.0))
    return max(MIN_FLOOR, float(np.quantile(need, COVER))) if len(need) else MIN_FLOOR


def calibrate(rows: list[dict], keys, inputs: str = "pred") -> dict | None:
    """{"source", "bias", "floor", "scale", "loso" (key: median, max |err|), "coverage_loso"}."""
    items = runs(rows, inputs)
    if len({it["scan"] for it in items}) < 2:
        return None
    source = {k: _best_source(items, k) for k in keys}
    bias = {k: float(np.median(_errors(items, k, source[k]))) for k in keys}
    res = {k: loso(items, k, source[k]) for k in keys}
    spr = {k: _spreads(items, k) for k in keys}
    scale = {k: best_scale(res[k], spr[k]) for k in keys}
    floor = {k: floor_for(res[k], spr[k], scale[k]) for k in keys}
    return {"source": source, "bias": bias, "floor": floor, "scale": scale,
            "unchecked": unchecked(rows, keys, inputs),
            "loso": {k: (float(np.median(np.abs(res[k]))), float(np.max(np.abs(res[k])))) for k in keys},
            "coverage_loso": _coverage_loso(items, keys, res, spr, scale), "runs": len(items)}


def best_scale(err: np.ndarray, spread: np.ndarray) -> float:
    """Of :data:`SCALES`, the one of least :func:`bar_nll`."""
    return min(SCALES, key=lambda sc: bar_nll(err, spread, sc))


def bar_nll(err: np.ndarray, spread: np.ndarray, scale: float) -> float:
    """Mean Gaussian negative log-likelihood (less its constant) of the errors ``err`` (mm)
    under the bars ``hypot(floor_for(...), scale * spread)``."""
    bar = np.hypot(floor_for(err, spread, scale), scale * spread)
    return float(np.mean(np.log(bar) + 0.5 * (err / bar) ** 2))


def _coverage_loso(items, keys, res, spr, scale: dict) -> float:
    """Fraction within one bar when the FLOOR too comes from the other scan's runs."""
    scans = np.array([it["scan"] for it in items])
    hits = []
    for k in keys:
        for s in set(scans):
            f = floor_for(res[k][scans != s], spr[k][scans != s], scale[k])
            hits += list(np.abs(res[k][scans == s]) <= np.hypot(f, scale[k] * spr[k][scans == s]))
    return float(np.mean(hits))


def print_calibration(cal: dict, keys) -> None:
    print(f"\n== calibration on predictions ({cal['runs']} runs), leave-one-scan-out: source, bias "
          f"taken off, |error| median / max, FLOOR, SCALE")
    print("| mm | source | bias | error median / max | FLOOR | SCALE | UNCHECKED |\n|---|---|---|---|---|---|---|")
    for k in keys:
        md, mx = cal["loso"][k]
        print(f"| {k[:-3].replace('_', ' ')} | {'+'.join(cal['source'][k])} | {cal['bias'][k]:+.1f} | "
              f"{md:.1f} / {mx:.1f} | {cal['floor'][k]:.1f} | {cal['scale'][k]} | {cal['unchecked'][k]:.1f} |")
    print(f"leave-one-scan-out: {100 * cal['coverage_loso']:.0f} % of true values within one bar")
