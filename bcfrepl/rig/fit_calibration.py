"""The twin fit's intervals calibrated on hidden robots: split conformal over the fit study's sets.

Why: the fit's model misses the rig's world by an error that every trial of one robot shares and
that lies partly along the parameters (the fit absorbs it; the fit study's block shows every
interval computed from one robot's own logs covering the truth less often than stated). Only
robots whose truth is known measure that error: the fit study's hidden robots, drawn uniformly from
the family's bounds by a seed, recorded on the emulated rig and fitted blind.

How (split conformal prediction: Vovk, Gammerman and Shafer 2005; Lei et al. 2018, JASA 113:1094):
each fitted parameter with an effect of every calibration set gives a score, its error in units of
its base interval's half-width, ``|fit - truth| / h`` (:data:`BASE`: the parametric bootstrap's
interval, whose width comes from 400 draws and carries the replay's error's shape: a scale with
little noise of its own, where the jackknife's comes from 5 logs); the factor is the
``ceil((n + 1) * level)``-th smallest of the ``n`` scores (:func:`conformal_factor`); a new fit's
interval is its value +- factor x its own base half-width, cut at the bounds
(:func:`calibrated_interval`). If the new robot is exchangeable with the calibration's (drawn from
the same bounds, recorded on the same rig), the interval contains its truth with probability at
least ``level``, marginally over robots and parameters, whatever the error's form. For a physical
robot that is an assumption: the emulated rig's error is the twin's error against the emulator's
world, not against water; the calibration says how wide the intervals must at least be.

The check (:func:`cross_check`): each seed's sets are scored with the factor of the other seed's
alone (held out from it), so the reported coverage is never in-sample. ``bcfrepl rig fit`` uses the
factor of every set of the stored study's two seeds (:func:`load`, from :data:`STUDY_JSON`), and
:func:`validate` scores that factor on the sets of a third seed, drawn and fitted after it was fixed.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from .. import paths

#: the stored fit study the calibration is taken from (written by ``bcfrepl rig fit-study``)
STUDY_JSON = paths.DATA / "rig" / "fit_study.json"
#: the interval whose half-width scales the scores (module doc: why this one)
BASE = "parametric"
LEVEL = 0.95


def _rows(results: list[dict], family_bounds: dict) -> list[dict]:
    """Per fitted parameter of every set: value, truth, the base interval, the bounds; those whose base
    interval is the whole bounds (no effect on the fitted logs) left out."""
    out = []
    for r in results:
        for p in r["parameters"]:
            base = p.get(f"ci95_{BASE}")
            if base is None or p.get("truth") is None or p["key"] not in family_bounds:
                continue
            lo, hi = family_bounds[p["key"]]
            if abs(base[0] - lo) <= 1e-12 * max(1.0, abs(lo)) and abs(base[1] - hi) <= 1e-12 * max(1.0, abs(hi)):
                continue
            out.append(
                {
                    "set": r.get("set"),
                    "key": p["key"],
                    "value": p["value"],
                    "truth": p["truth"],
                    "base": base,
                    "bounds": (lo, hi),
                }
            )
    return out


def wilson(k: int, n: int, level: float = 0.95) -> list | None:
    """The Wilson score interval of a rate k / n (scipy's): how far a coverage over n parameters may fall
    from its true rate by chance; None for n = 0."""
    from scipy.stats import binomtest

    if n == 0:
        return None
    ci = binomtest(k, n).proportion_ci(confidence_level=level, method="wilson")
    return [float(ci.low), float(ci.high)]


def rate(covered: int, n: int) -> dict:
    """A coverage: n, covered, the rate and its Wilson range."""
    return {"n": n, "covered": covered, "coverage": covered / n if n else None, "wilson95": wilson(covered, n)}


def scores(rows: list[dict]) -> np.ndarray:
    """|fit - truth| / the base interval's half-width, per row."""
    return np.array([abs(r["value"] - r["truth"]) / max(0.5 * (r["base"][1] - r["base"][0]), 1e-300) for r in rows])


def conformal_factor(s, level: float = LEVEL) -> float:
    """The split-conformal factor: the ``ceil((n + 1) level)``-th smallest score (inf when n is too small)."""
    s = np.sort(np.asarray(s, float))
    k = math.ceil((len(s) + 1) * level)
    return float(s[k - 1]) if 1 <= k <= len(s) else float("inf")


def calibrated_interval(value: float, base: tuple, factor: float, lo: float, hi: float) -> list[float]:
    """value +- factor x the base interval's half-width, cut at the bounds [lo, hi]."""
    h = 0.5 * (base[1] - base[0])
    return [float(max(lo, value - factor * h)), float(min(hi, value + factor * h))]


def _bounds(family: str) -> dict:
    from bcfrepl.selection.design import FAMILIES

    return {f.key: (f.lower, f.upper) for f in FAMILIES[family].free}


def _covers(rows: list[dict], factor: float, identifiable_fraction: float) -> list[tuple[bool, bool]]:
    """Per row: (its calibrated interval contains the truth, the interval is narrower than
    ``identifiable_fraction`` of the bounds)."""
    out = []
    for r in rows:
        lo, hi = r["bounds"]
        a, b = calibrated_interval(r["value"], r["base"], factor, lo, hi)
        out.append((a <= r["truth"] <= b, (b - a) < identifiable_fraction * (hi - lo)))
    return out


def _rates(c: list[tuple[bool, bool]]) -> dict:
    """How often the calibrated intervals contain the truth (:func:`_covers`'s pairs): over every parameter
    with an effect, and over those the interval calls identifiable."""
    ident = [ok for ok, i in c if i]
    return {"all": rate(sum(ok for ok, _ in c), len(c)), "identifiable": rate(sum(ident), len(ident))}


def _per_parameter(rows: list[dict], c: list[tuple[bool, bool]]) -> dict:
    """:func:`_covers`'s pairs of ``rows`` as a coverage rate per parameter key."""
    per: dict = {}
    for r, (ok, _) in zip(rows, c):
        n, k = per.get(r["key"], (0, 0))
        per[r["key"]] = (n + 1, k + int(ok))
    return {key: rate(k, n) for key, (n, k) in per.items()}


def cross_check(doc: dict, family: str = "ebt", level: float = LEVEL) -> dict | None:
    """Each seed's sets of the study ``doc`` (its main sets and its confirmation's) scored with the factor
    of the other seed's alone; and the factor of both (what ``bcfrepl rig fit`` uses). None without a
    confirmation seed."""
    from .fit_replay import IDENTIFIABLE_FRACTION

    conf = doc.get("confirmation")
    if not conf:
        return None
    b = _bounds(family)
    seeds = [(doc.get("record") or {}).get("seed"), (conf.get("record") or {}).get("seed")]
    groups = [_rows(doc["results"], b), _rows(conf["results"], b)]
    out = {"level": level, "base": BASE, "identifiable_fraction": IDENTIFIABLE_FRACTION, "seeds": {}}
    held_covers = []  # per row of both seeds, held out: each seed's sets with the other's factor
    for i, (seed, rows) in enumerate(zip(seeds, groups)):
        other = groups[1 - i]
        f = conformal_factor(scores(other), level)
        c = _covers(rows, f, IDENTIFIABLE_FRACTION)
        held_covers += c
        out["seeds"][str(seed)] = {"calibrated_by_seed": seeds[1 - i], "factor": f, "scores": len(other)} | _rates(c)
    out["held_out_per_parameter"] = _per_parameter(groups[0] + groups[1], held_covers)
    held = [out["seeds"][str(s)] for s in seeds]
    for k in ("all", "identifiable"):
        out[f"held_out_{k}"] = rate(sum(h[k]["covered"] for h in held), sum(h[k]["n"] for h in held))
    every = groups[0] + groups[1]
    out["factor"] = conformal_factor(scores(every), level)
    out["scores"] = len(every)
    return out


def validate(doc: dict, family: str = "ebt", level: float = LEVEL) -> dict | None:
    """The factor ``bcfrepl rig fit`` reports (:func:`calibration`: from the study's main and confirmation
    sets) scored on the study's validation sets (``doc['validation']``: hidden robots of a third seed,
    drawn and fitted after the factor was fixed, never part of it): how often the interval it reports
    contains their truth. None without validation sets or a calibration."""
    from .fit_replay import IDENTIFIABLE_FRACTION

    val, cal = doc.get("validation"), calibration(doc, family, level)
    if not val or not cal:
        return None
    rows = _rows(val["results"], _bounds(family))
    c = _covers(rows, cal["factor"], IDENTIFIABLE_FRACTION)
    return {
        "seed": (val.get("record") or {}).get("seed"),
        "factor": cal["factor"],
        "scores": cal["scores"],
        "calibrated_by_seeds": cal["seeds"],
        "level": level,
        "identifiable_fraction": IDENTIFIABLE_FRACTION,
        "per_parameter": _per_parameter(rows, c),
    } | _rates(c)


def calibration(doc: dict, family: str = "ebt", level: float = LEVEL) -> dict | None:
    """The factor from every set of the study ``doc`` (main and confirmation), or None when the study is of
    another family or has too few scores."""
    if (doc.get("config") or {}).get("family", "ebt") != family:
        return None
    b = _bounds(family)
    rows = _rows(doc["results"], b) + _rows((doc.get("confirmation") or {}).get("results", []), b)
    f = conformal_factor(scores(rows), level)
    if not math.isfinite(f):
        return None
    seeds = [(doc.get("record") or {}).get("seed"), ((doc.get("confirmation") or {}).get("record") or {}).get("seed")]
    return {
        "factor": f,
        "scores": len(rows),
        "level": level,
        "base": BASE,
        "family": family,
        "sets": len(doc["results"]) + len((doc.get("confirmation") or {}).get("results", [])),
        "seeds": [s for s in seeds if s is not None],
        "from": str(STUDY_JSON.relative_to(paths.ROOT)) if STUDY_JSON.is_relative_to(paths.ROOT) else str(STUDY_JSON),
    }


def load(family: str = "ebt", path: Path = STUDY_JSON) -> dict | None:
    """:func:`calibration` of the stored study, or None when there is none for ``family``; with its
    validation on a third seed (:func:`validate`) where the study has one."""
    p = Path(path)
    if not p.is_file():
        return None
    doc = json.loads(p.read_text())
    cal = calibration(doc, family)
    v = (doc.get("validation") or {}).get("calibrated")
    if cal and v and v.get("factor") == cal["factor"]:
        cal["validation"] = {"seed": v["seed"], "all": v["all"], "identifiable": v["identifiable"]}
    return cal
