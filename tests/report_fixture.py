"""Small inputs for the report's tests: a replication table in the notebooks' format (with or
without the ``set`` column), a figure for each paper section (one 3000 px wide), a wide
markdown table, durations and a verify result."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd

# (quantity, gait, paper, model A, model B, kind, set, why)
ROWS = [
    ("F_a at the paper's posture lag (N), 1 Hz", "anguilliform", 1.8, 1.78, 1.64, "fitted", "fitted", ""),
    ("F_a at the paper's posture lag (N), 1 Hz", "carangiform", 4.2, 3.92, 3.43, "fitted", "fitted", ""),
    ("shared lag with F_a = F_d (rad)", "anguilliform", 0.942, 0.9371234, 0.5, "derived", "derived", ""),
    (
        "sim fin-track wavelength (cm), 1 Hz",
        "anguilliform",
        12.2,
        14.2345,
        -8.61,
        "held out",
        "validation",
        "a cause that is long enough to wrap over several lines of the table at 1280 px " * 3,
    ),
    ("sim fin-track wavelength (cm), 1 Hz", "carangiform", 38.0, -18.0, 40.1, "held out", "validation", ""),
    ("track wavelength ratio ang/sub", "-", 0.5, 0.771, 0.52, "held out", "validation", "follows the wavelengths"),
    (
        "combined force F_c on the rig (N)",
        "anguilliform",
        1.7,
        1.8,
        1.8,
        "held out",
        "by construction",
        "by construction: each trained gait meets its F_d",
    ),
    ("mean thrust Fx on the mount (N), Fig. 4", "anguilliform", 0.4, 0.959, 0.41, "held out", "test", ""),
    ("speed over 0.7 - 1.6 Hz (cm/s), min", "anguilliform", 12.0, 10.4, 11.0, "held out", "validation", ""),
    ("CoT (J/m) at 1.0 Hz", "anguilliform", 116.0, 51.6, 1420.123, "held out", "test", "power model"),
    ("max turning rate (deg/s), D = [0,.3,.3,.3]", "carangiform", 45.0, 72.9, 44.0, "held out", "test", ""),
    ("CoTu (J/rad) at 1.0 Hz", "anguilliform", 58.0, 16.6, 0.00034, "held out", "test", ""),
    ("backward speed (cm/s), small head", "backward", 8.0, 9.79, 1.59, "held out", "test", ""),
    ("a claim no section knows", "-", 1.0, 1.0, 3.0, "held out", "test", ""),
]
MODELS = ("quasi-steady", "inertia")

FIGURES = [
    "fig01_bcf_continuum.png",
    "fig03_cpg_phase_locking.png",
    "fig_calibration_force_speed_vs_lag.png",
    "fig05b_fin_tracks.png",
    "fig06c_combined_force_rig.png",
    "fig08a_speed_vs_frequency.png",
    "fig08b_turning_rate_vs_frequency.png",
    "fig09_backward.png",
    "fig_speed_limits_factors.png",
    "zz_unsorted_figure.png",
]


def _verdict(paper, ours):
    from bcfrepl.replication import verdict

    return verdict(paper, ours)


def replication_table(with_set: bool = True) -> pd.DataFrame:
    rows = []
    for q, g, p, a, b, kind, s, why in ROWS:
        r = {"quantity": q, "gait": g, "paper": p, MODELS[0]: a, MODELS[1]: b}
        r.update({f"verdict ({m})": _verdict(p, v) for m, v in zip(MODELS, (a, b))})
        r["kind"] = kind
        if with_set:
            r["set"] = s
        r["why (where known)"] = why
        rows.append(r)
    return pd.DataFrame(rows)


def _png(path: Path, width_px: int, height_px: int, seed: int) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(width_px / 100, height_px / 100), dpi=100)
    rng = np.random.default_rng(seed)
    ax.plot(np.cumsum(rng.normal(size=50)))
    ax.set_title(path.stem)
    fig.savefig(path)
    plt.close(fig)


def write(root: Path, with_set: bool = True) -> tuple[Path, Path]:
    """Write the fixture under ``root``; returns (figures dir, build dir)."""
    figs, built = root / "figures", root / "build"
    figs.mkdir(parents=True, exist_ok=True)
    built.mkdir(parents=True, exist_ok=True)
    replication_table(with_set).to_csv(figs / "table_replication.csv", index=False)
    for i, name in enumerate(FIGURES):
        _png(figs / name, 3000 if i == 3 else 640, 400, i)
    cols = [f"column {i}" for i in range(22)]
    wide = "| " + " | ".join(cols) + " |\n|" + "---|" * len(cols) + "\n"
    wide += "| " + " | ".join(f"{1234.56789 * (i + 1):.5f}" for i in range(len(cols))) + " |\n"
    (figs / "table_sec5_1_wavelengths.md").write_text(wide)
    (figs / "table1_cot.md").write_text("| gait | paper | ours |\n|---|---|---|\n| anguilliform | 116 | 51.61234 |\n")
    (figs / "timings").mkdir(exist_ok=True)
    (figs / "timings" / "sec5_1_trpo_training.csv").write_text("F_d (N),train wall (s)\n1.8,123.456789\n")
    (built / "durations.json").write_text(
        json.dumps({"profile": "quick", "seed": 0, "durations": {"01_bcf_locomotion": 12.34, "07_conclusions": 3.0}})
    )
    (built / "verify.json").write_text(
        json.dumps(
            {
                "identical": True,
                "n_files": 12,
                "n_numbers": 244,
                "n_numbers_differing": 0,
                "differing": {},
                "date": "2026-12-15",
                "commit": "abc1234",
                "profile": "quick",
            }
        )
    )
    return figs, built
