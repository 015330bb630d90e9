"""The report and the preset of the twin's fit (:mod:`bcfrepl.rig.fit`, steps 5 - 6): what it found, how it predicts.

:func:`_report` (the fit's result as plain data), :func:`_predictions` (every held-out log predicted by
the fit and by the unfitted default), :func:`log_rows`, :func:`held_out_score`, :func:`format_report`
(the text ``bcfrepl rig fit`` prints) and the preset written as a parameter file (:func:`write_preset`).
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from ..params import FITTED_DIR, save_params
from .fit_replay import (
    CI_LEVEL,
    FTOL,
    IDENTIFIABLE_FRACTION,
    JAC_STEP,
    N_BOOT,
    N_HARMONICS,
    SPEED_SCALE_CM_S,
    YAW_SCALE_DEG_S,
    Objective,
    _rms,
    residuals,
    simulate,
)


def _report(fam, config, trials, fit_i, held_i, names, chosen, x_start, z1, z, iv, ident, nil, sens, ci) -> dict:
    lo, width = fam.lower, fam.upper - fam.lower
    rows = []
    pos = {k: j for j, k in enumerate(ci)}
    for k, f in enumerate(fam.free):
        row = {"key": f.key, "lower": f.lower, "upper": f.upper, "start": float(lo[k] + x_start[k] * width[k])}
        row["value"] = float(lo[k] + z[k] * width[k])
        if not chosen[k]:
            row.update({"fitted": False, "identifiable": None, "note": "not fitted (--only)"})
        else:
            j = pos[k]
            a, b = (float(lo[k] + v * width[k]) for v in iv[k])
            row.update(
                {
                    "fitted": True,
                    "stage1_value": float(lo[k] + z1[k] * width[k]),
                    "ci95": [a, b],
                    "ci95_fraction_of_bounds": (b - a) / width[k],
                    "std_bootstrap": (b - a) / (2 * 1.96),
                    "sensitivity": float(sens[j]),
                    "identifiable": bool(ident[j]),
                    "at_bound": bool(z[k] < 1e-3 or z[k] > 1 - 1e-3),
                    "note": "no effect on the fitted logs: kept at the start"
                    if nil[j]
                    else (
                        ""
                        if ident[j]
                        else f"95 % interval spans >= {IDENTIFIABLE_FRACTION:.0%} of the bounds: not pinned down"
                    ),
                }
            )
        rows.append(row)
    return {
        "family": fam.name,
        "config": {k: (list(v) if isinstance(v, tuple) else v) for k, v in vars(config).items()},
        "protocol": {
            "n_harmonics": N_HARMONICS,
            "n_boot": N_BOOT,
            "ci_level": CI_LEVEL,
            "identifiable_fraction": IDENTIFIABLE_FRACTION,
            "jacobian_step": JAC_STEP,
            "ftol": FTOL,
            "speed_scale_cm_s": SPEED_SCALE_CM_S,
            "yaw_scale_deg_s": YAW_SCALE_DEG_S,
        },
        "fitted_logs": [trials[i].path.name for i in fit_i],
        "held_out_logs": [trials[i].path.name for i in held_i],
        "parameters": rows,
        "params": fam.apply(lo + z * width),
    }


def log_rows(trials, sims, held_i) -> list[dict]:
    """Per log: what was measured and what a set's replay predicts (thrust: mean, lateral amplitude,
    profile rms; free: speed and yaw rate)."""
    rows = []
    for i, (tr, s) in enumerate(zip(trials, sims)):
        row = {"file": tr.path.name, "trial": tr.trial, "freq_hz": tr.freq_hz, "held_out": i in held_i}
        row["angles"] = tr.angles_source
        if s.get("unstable"):
            row["unstable"] = True
        elif tr.kind == "thrust":
            meas, pred = tr.profile, s["profile"]
            row.update(
                {
                    "measured_mean_thrust_N": float(meas[0]),
                    "predicted_mean_thrust_N": float(pred[0]),
                    "measured_lateral_amplitude_N": float(meas[N_HARMONICS + 2]),
                    "predicted_lateral_amplitude_N": float(pred[N_HARMONICS + 2]),
                    "profile_rms_N": _rms(pred - meas),
                }
            )
        else:
            row.update(
                {
                    "measured_speed_cm_s": tr.speed_cm_s,
                    "predicted_speed_cm_s": s["speed_cm_s"],
                    "speed_rel_error": (s["speed_cm_s"] - tr.speed_cm_s) / abs(tr.speed_cm_s)
                    if tr.speed_cm_s
                    else float("nan"),
                    "measured_yaw_rate_deg_s": tr.yaw_rate_deg_s,
                    "predicted_yaw_rate_deg_s": s["yaw_rate_deg_s"],
                }
            )
        rows.append(row)
    return rows


def held_out_score(row: dict) -> float:
    """One held-out log's error: a thrust log's profile rms (N), a free log's |relative speed error|."""
    if row.get("unstable"):
        return float("inf")
    return row["profile_rms_N"] if "profile_rms_N" in row else abs(row["speed_rel_error"])


def _predictions(fam, trials, held_i, fit_i, every: Objective, z, obj: Objective) -> dict:
    """Every log predicted by the fitted set and by the unfitted default; the held-out ones compared."""
    from ..params import load_params

    rows = log_rows(trials, every.sims(z), held_i)
    default = load_params("default")
    d_rows = log_rows(trials, simulate(default, trials), held_i)
    comp = []
    for r, d in zip(rows, d_rows):
        if r["held_out"]:
            comp.append({"file": r["file"], "fit": held_out_score(r), "default": held_out_score(d)})
            r["default_prediction"] = {k: v for k, v in d.items() if k.startswith("predicted_") or k.endswith("_error")}
    beats = [c["fit"] < c["default"] for c in comp]
    verdict = (
        "no held-out log"
        if not comp
        else "the fit beats the unfitted default on every held-out log"
        if all(beats)
        else f"the fit does NOT beat the unfitted default on {beats.count(False)} of {len(beats)} held-out logs"
    )
    d_fit = [d_rows[i] for i in fit_i]
    rms_default = _rms(residuals(simulate(default, [trials[i] for i in fit_i]), [trials[i] for i in fit_i]))
    return {
        "logs": rows,
        "held_out_vs_default": comp,
        "beats_default": bool(comp) and all(beats),
        "verdict": verdict,
        "rms_default": rms_default if d_fit is not None else None,
    }


def preset_path(out: str) -> Path:
    """``NAME`` -> data/params/fitted/NAME.json (loaded by ``--params NAME``); a path ending .json as is."""
    if out.endswith(".json") or "/" in out:
        return Path(out)
    if not out.replace("-", "").replace("_", "").isalnum():
        raise ValueError(f"--out: a preset name (letters, digits, - and _) or a .json path, got {out!r}")
    return FITTED_DIR / f"{out}.json"


def write_preset(report: dict, out: str) -> Path:
    """The fitted set as a parameter file, with the fit's report (minus the set) as its provenance."""
    path = preset_path(out)
    name = path.stem
    prov = {k: v for k, v in report.items() if k != "params"}
    prov["by"] = "bcfrepl.rig.fit"
    prov["date"] = time.strftime("%Y-%m-%d")
    return save_params(report["params"].replace(name=name), path, provenance=_jsonable(prov))


def _jsonable(o):
    if isinstance(o, dict):
        return {k: _jsonable(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_jsonable(v) for v in o]
    if isinstance(o, (np.floating, float)):
        return float(o) if np.isfinite(o) else None
    if isinstance(o, np.integer):
        return int(o)
    if isinstance(o, np.bool_):
        return bool(o)
    return o


def format_report(rep: dict) -> str:
    """The fit as text: the search, the parameters (start, fit, 95 % interval, identifiable), the noise
    floor, every log's prediction, the held-out logs against the unfitted default, the design table."""
    st = rep.get("search", {}).get("stage1", {})
    lines = [
        f"family {rep['family']}: {len(rep['fitted_logs'])} logs fitted, {len(rep['held_out_logs'])} held out; "
        f"rms residual {rep['rms_fit']:.3f} (the unfitted default: {rep.get('rms_default', float('nan')):.3f}; "
        f"noise floor {rep.get('noise_floor', {}).get('rms_N', float('nan')):.3f}; the model's error beyond it "
        f"{rep.get('discrepancy', {}).get('N', float('nan')):.3f}, from the {rep.get('discrepancy', {}).get('from')}); "
        f"{rep['evaluations']} replays in {rep['wall_s']:.0f} s",
    ]
    if st:
        lines.append(
            f"search: the start scores {st['screen_start_rms']:.3f}, the screen's best {st['screen_best_rms']:.3f}; "
            + "; ".join(
                f"local {r['start_rms']:.3f} -> {r['rms']:.3f} ({r['iterations']} it, {r['stop']})" for r in st["local"]
            )
            + f"; stop: {st.get('stop')}"
        )
        if st.get("hops"):
            lines.append(
                "  then hops along the sloppiest directions: "
                + "; ".join(f"{h['start_rms']:.3f} -> {h['rms']:.3f}" for h in st["hops"])
            )
        if str(st.get("stop", "")).startswith("budget"):
            lines.append(
                f"  the best end was not reached twice in {st.get('local_searches')} local searches: the objective has "
                "several minima (docs/logs_and_rig.md, the fit study), and a lower one may exist; --max-starts buys "
                "more searches"
                + ("" if st.get("hops") else ", --hops moves from the best end along the sloppiest directions")
            )
    cal = rep.get("calibration")
    lines.append(
        f"95 % intervals: {rep.get('interval_method')}"
        + (
            f" (the {cal['base']} interval's half-width x {cal['factor']:.2f}, the factor split conformal "
            f"prediction gave over {cal['sets']} hidden robots of the fit study, {cal['from']}: valid for robots "
            "like the study's; for a physical robot, at least this wide"
            + (
                f"; on a third seed's robots, never part of it, they contain the truth for "
                f"{cal['validation']['all']['covered']} of {cal['validation']['all']['n']} parameters with an effect"
                if cal.get("validation")
                else ""
            )
            + ")"
            if cal
            else " (no calibration on hidden robots for this family: covers the truth less often than stated "
            "where the logs share a model error; see the fit study)"
        )
    )
    lines.append(f"{'parameter':22s} {'start':>8s} {'fitted':>8s} {'95 % interval':>21s}  identifiable")
    for p in rep["parameters"]:
        if not p["fitted"]:
            lines.append(f"{p['key']:22s} {p['start']:8.4g} {p['value']:8.4g} {'':>21s}  {p['note']}")
            continue
        a, b = p["ci95"]
        lines.append(
            f"{p['key']:22s} {p['start']:8.4g} {p['value']:8.4g} {f'[{a:.4g}, {b:.4g}]':>21s}  "
            + ("yes" if p["identifiable"] else f"no: {p['note']}")
        )
    lines.append("")
    for r in rep["logs"]:
        tag = "held-out" if r["held_out"] else "fitted  "
        if r.get("unstable"):
            lines.append(f"{tag} {r['file']}: the replay is unstable on the fitted set")
        elif "measured_mean_thrust_N" in r:
            lines.append(
                f"{tag} {r['file']}: thrust {r['measured_mean_thrust_N']:+.3f} N measured, "
                f"{r['predicted_mean_thrust_N']:+.3f} predicted; lateral amplitude "
                f"{r['measured_lateral_amplitude_N']:.3f} / "
                f"{r['predicted_lateral_amplitude_N']:.3f} N; profile rms {r['profile_rms_N']:.3f} N"
            )
        else:
            lines.append(
                f"{tag} {r['file']}: speed {r['measured_speed_cm_s']:.2f} cm/s measured, "
                f"{r['predicted_speed_cm_s']:.2f} predicted ({r['speed_rel_error']:+.1%}); yaw rate "
                f"{r['measured_yaw_rate_deg_s']:+.1f} / {r['predicted_yaw_rate_deg_s']:+.1f} deg/s"
            )
    if rep.get("held_out_vs_default"):
        lines.append("")
        lines.append("held out, fitted vs the unfitted default (thrust: profile rms N; free: |speed error|):")
        for c in rep["held_out_vs_default"]:
            lines.append(f"  {c['file']}: {c['fit']:.3f} vs {c['default']:.3f}")
        lines.append(rep["verdict"])
    if rep.get("design"):
        keys = list(rep["design"][0]["signal_to_noise"])
        lines += [
            "",
            "design: rms change per 10 % of a parameter's bounds over the log's noise (>= 1: the log sees it)",
        ]
        lines.append(f"{'log':40s} " + " ".join(f"{k[:10]:>10s}" for k in keys))
        for d in rep["design"]:
            lines.append(f"{d['file'][:40]:40s} " + " ".join(f"{d['signal_to_noise'][k]:10.2f}" for k in keys))
    return "\n".join(lines)
