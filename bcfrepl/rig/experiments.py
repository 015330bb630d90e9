"""The hardware experiments of the paper as batches of rig trials (Sec. 5.2, 6; Fig. 4, 6c, 7-9; Table 1).

What the ``hw_*`` notebooks call, one line per step: :func:`run_trials` runs a grid of
trials on a backend (or, given ``logs_dir``, picks the matching recorded logs instead),
:func:`summaries` turns their logs into one table with :func:`bcfrepl.rig.analyze.summarize`,
and :data:`PAPER` holds the paper's hardware numbers to show beside ours (FACTS.md).
"""

from __future__ import annotations

from pathlib import Path

from .. import paper, paths
from .trials import TrialSpec, default_out, run_trial

GAITS3 = paper.GAITS
FREQS_HZ = paper.FREQS_HZ

#: the paper's hardware values (Sec. 5.2, 6, Fig. 4, Table 1), all from :mod:`bcfrepl.paper`;
#: CoT/CoTu in J/m, J/rad (Table 1 read as x10^2)
PAPER = {
    "mean_force_N": paper.HW_MEAN_COMBINED_FORCE_N,  # Sec. 5.2, F_c
    "mean_thrust_N": {"anguilliform": paper.HW_MEAN_THRUST_ANG_N},  # Fig. 4
    "track_wavelength_cm": paper.HW_TRACK_WAVELENGTH_CM,  # Sec. 5.2
    "speed_range_cm_s": paper.SPEED_RANGE_CM_S,
    "cot_J_per_m": {g: paper.cot_J_per_m(g) for g in paper.GAITS},  # Table 1 x10^2, at FREQS_HZ
    "cotu_J_per_rad": {g: paper.cotu_J_per_rad(g) for g in paper.GAITS},
    "max_yaw_rate_deg_s": paper.TURN_MAX_DEG_S,  # Sec. 6.2
    "backward_speed_cm_s": paper.BACKWARD_SPEED_CM_S,  # Sec. 6.3, small head
}

PROFILE_SECONDS = {"smoke": 4.0, "quick": 8.0, "full": 15.0}


def setup_line(backend: str, hardware_config: str, profile: str, logs_dir: str = "") -> str:
    """What a hardware notebook runs on, in one line (backend and its config, trial length, logs)."""
    cfg = f" ({hardware_config or 'hardware/laptop/EMULATED.toml'})" if backend == "hardware" else ""
    logs = f" | recorded logs from {logs_dir}" if logs_dir else ""
    return f"backend {backend!r}{cfg} profile {profile}, {PROFILE_SECONDS[profile]} s per trial{logs}"


def run_trials(
    kind: str,
    gaits,
    freqs_hz,
    seconds: float,
    backend: str = "sim",
    seed: int = 0,
    logs_dir: str | Path | None = None,
    out_dir: Path | None = None,
    progress: bool = True,
    hardware_config: str = "",
) -> list[Path]:
    """One log per (gait, frequency): fresh trials on ``backend``, or the recorded logs in
    ``logs_dir`` named as ``bcfrepl rig run`` names them (KIND_GAIT_FREQhz_seedN.mcap).
    ``hardware_config``: the rig TOML of the hardware backend ('' = hardware/laptop/EMULATED.toml)."""
    out = []
    todo = [(g, f) for g in gaits for f in freqs_hz]
    if logs_dir:
        d = Path(logs_dir)
        for g, f in todo:
            matches = sorted(d.glob(f"{kind}_{g}_{f:g}hz_seed*.mcap"))
            if not matches:
                raise FileNotFoundError(f"no recorded {kind} log for {g} at {f:g} Hz in {d}")
            out.append(matches[0])
        return out
    out_dir = Path(out_dir or paths.BUILD / "rig_logs")
    out_dir.mkdir(parents=True, exist_ok=True)
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=len(todo), desc=f"{kind} trials", unit="trial")
    for g, f in todo:
        spec = TrialSpec(kind=kind, gait=g, freq_hz=f, seconds=seconds, seed=seed, hardware_config=hardware_config)
        res = run_trial(spec, out_dir / default_out(spec).name, backend=backend, progress=False)
        if not res.ok:
            raise RuntimeError(f"{kind} trial {g} {f} Hz: {res.stop_reason}")
        out.append(res.path)
        if bar is not None:
            bar.update(1)
    if bar is not None:
        bar.close()
    return out


def summaries(logs):
    """A pandas table: one row per log (bcfrepl.rig.analyze.summarize)."""
    import pandas as pd

    from .analyze import summarize

    return pd.DataFrame([summarize(p) for p in logs])


def write_sample_logs(out_dir: Path | None = None) -> list[Path]:
    """The small sample logs shipped in data/logs/ (one per kind, from the twin)."""
    out_dir = Path(out_dir or paths.DATA / "logs")
    out_dir.mkdir(parents=True, exist_ok=True)
    specs = [
        TrialSpec(kind="thrust", gait="anguilliform", seconds=6.0),
        TrialSpec(kind="swim", gait="sub-carangiform", seconds=8.0),
        TrialSpec(kind="turn", gait="sub-carangiform", freq_hz=1.3, seconds=8.0),
        TrialSpec(kind="backward", gait="backward", seconds=8.0),
    ]
    return [run_trial(s, out_dir / default_out(s).name, progress=False).path for s in specs]
