"""The paper's reported numbers, each once, with where it is reported and its unit (Hameed et al. 2025).

Every number the suite compares with, fits to or draws beside its own comes from here (the
replication tables, the model-selection study, the rig's experiments, the video chain, the
notebooks and the docs); ``tests/test_paper.py`` finds no copy of them typed elsewhere.
:data:`NUMBERS` lists each entry with its section, figure or table, unit and the words the
paper uses (``docs/replication.md`` shows it as a generated table).

Readings of the paper (the suite's decisions, not the paper's numbers) are kept apart at the
end (:data:`WAVE_FRACTION_READING`, :data:`TABLE1_SCALE`) and say so.

Gaits are keyed ``anguilliform``, ``sub-carangiform``, ``carangiform`` (:data:`GAITS`); the
paper's "hw" is the robot (the rig, the pool), its "sim" its own simulation (Sec. 5.1).
"""

from __future__ import annotations

from dataclasses import dataclass

GAITS = ("anguilliform", "sub-carangiform", "carangiform")


@dataclass(frozen=True)
class Reported:
    """One reported number (or a group of them, per gait or per frequency)."""

    name: str  #: the module attribute that holds it
    where: str  #: section / figure / table of the paper
    unit: str
    measured: str  #: "sim" (the paper's simulation), "hw" (its robot) or "setting" (a value it chose)
    words: str  #: what the paper says, briefly


# --- training and the controller (Sec. 3, Table 2) --------------------------------------
TRAIN_FREQ_HZ = 1.0  #: tail-beat frequency held in training and in Sec. 5 (Table 2)
TRAIN_AMPLITUDE_RAD = 0.3  #: joint amplitude U_i held in training (Table 2)
DISCOUNT_GAMMA = 0.99  #: TRPO discount (Table 2)
KL_DELTA = 0.001  #: TRPO trust-region bound (Table 2)
POLICY_HIDDEN = (64, 64)  #: MLP hidden layers (Sec. 3.3)

# --- Sec. 5.1: simulation (Fig. 5) --------------------------------------------------------
#: desired force F_d of the three trained gaits, N (Sec. 5.1, Fig. 5; "1.8 N, 3.0 N, to 4.2 N")
FORCE_TARGETS_N = {"anguilliform": 1.8, "sub-carangiform": 3.0, "carangiform": 4.2}
#: fin-track wavelength of the simulated gaits at 1 Hz, cm (Sec. 5.1, Fig. 5b)
SIM_TRACK_WAVELENGTH_CM = {"anguilliform": 12.2, "sub-carangiform": 24.5, "carangiform": 38.0}
#: ratios of the simulated wavelengths (Sec. 5.1): lambda_1 / lambda_2, lambda_2 / lambda_3
SIM_RATIO_ANG_SUB = 0.5
SIM_RATIO_SUB_CAR = 0.6

# --- Sec. 5.2: the robot on the rig (Fig. 4, 6, 7) ----------------------------------------
#: fin-track wavelength on the robot at 1 Hz, cm (Sec. 5.2, Fig. 6b)
HW_TRACK_WAVELENGTH_CM = {"anguilliform": 13.0, "sub-carangiform": 24.0, "carangiform": 40.0}
#: ratios of the robot's wavelengths (Sec. 5.2)
HW_RATIO_ANG_SUB = 0.54
HW_RATIO_SUB_CAR = 0.6
#: mean combined force F_c on the rig, N (Sec. 5.2, Fig. 6c; "around 1.7 N", "2.9 N and 4.1 N")
HW_MEAN_COMBINED_FORCE_N = {"anguilliform": 1.7, "sub-carangiform": 2.9, "carangiform": 4.1}
#: mean thrust Fx of the anguilliform gait on the rig, N (read off Fig. 4)
HW_MEAN_THRUST_ANG_N = 0.4

# --- Sec. 6: free swimming in the pool (Fig. 8, 9, Table 1) --------------------------------
FREQS_HZ = (0.7, 1.0, 1.3, 1.6)  #: the four test frequencies (Sec. 6, Table 1, Fig. 8)
#: straight-swimming speed, (min, max) over FREQS_HZ, cm/s (Sec. 6.1, Fig. 8 left)
SPEED_RANGE_CM_S = {"anguilliform": (12.0, 17.0), "sub-carangiform": (22.5, 36.0), "carangiform": (30.0, 45.0)}
#: the frequencies of the speed range's ends, Hz, where the paper gives them (Sec. 6.1: the sub-carangiform only)
SPEED_RANGE_FREQS_HZ = {"sub-carangiform": (0.7, 1.6)}
#: Table 1's CoT as printed, in its unit label "x10^2 J/m", at FREQS_HZ
TABLE1_COT_PRINTED = {
    "anguilliform": (1.29, 1.16, 1.17, 1.23),
    "sub-carangiform": (0.88, 0.73, 0.71, 0.67),
    "carangiform": (1.15, 0.85, 0.82, 0.77),
}
#: Table 1's CoTu as printed, in its unit label "x10^2 J/rad", at FREQS_HZ
TABLE1_COTU_PRINTED = {
    "anguilliform": (0.61, 0.58, 0.53, 0.96),
    "sub-carangiform": (0.32, 0.30, 0.28, 0.32),
    "carangiform": (0.51, 0.47, 0.44, 0.46),
}
TURN_OFFSETS_RAD = (0.0, 0.3, 0.3, 0.3)  #: the CPG deviations D_i for turning (Sec. 6.2)
#: maximum turning rate over FREQS_HZ with TURN_OFFSETS_RAD, deg/s (Sec. 6.2, Fig. 8 right)
TURN_MAX_DEG_S = {"anguilliform": 25.0, "sub-carangiform": 57.0, "carangiform": 45.0}
TURN_SUB_PEAK_FREQ_HZ = 1.3  #: the sub-carangiform's maximum is at 1.3 Hz (Sec. 6.2)
TURN_CAR_RANGE_DEG_S = (40.0, 45.0)  #: the carangiform's turning rates "ranging from 40 to 45" (Sec. 6.2)
#: backward swimming speed with the small head and a negative F_d, cm/s (Sec. 6.3, Fig. 9)
BACKWARD_SPEED_CM_S = 8.0
#: three gaits on one robot in Li et al. (2011), averaged speeds, cm/s (quoted in Sec. 7)
LI_2011_SPEEDS_CM_S = (17.0, 21.0, 22.0)

# --- readings (the suite's decisions about the paper's words, not reported numbers) --------
#: Table 1's "x10^2 J/m": the printed values are read as x100 (FACTS.md; physics.md)
TABLE1_SCALE = 100.0
#: Sec. 5.1's posture words read as the fraction of a wavelength over the tail's joints:
#: "almost half" / "almost one quarter" / "even less than one quarter" (bcfrepl.claims.FITTED_TARGETS)
WAVE_FRACTION_READING = {"anguilliform": 0.45, "sub-carangiform": 0.25, "carangiform": 0.125}


def cot_J_per_m(gait: str) -> tuple:
    """Table 1's CoT of ``gait`` at :data:`FREQS_HZ` in J/m (the x100 reading)."""
    return tuple(round(v * TABLE1_SCALE, 9) for v in TABLE1_COT_PRINTED[gait])


def cotu_J_per_rad(gait: str) -> tuple:
    """Table 1's CoTu of ``gait`` at :data:`FREQS_HZ` in J/rad (the x100 reading)."""
    return tuple(round(v * TABLE1_SCALE, 9) for v in TABLE1_COTU_PRINTED[gait])


def sim_speed_1hz_cm_s(gait: str) -> float:
    """The paper's simulated fin-track wavelength at 1 Hz read as a speed (distance per tail
    beat times 1 Hz, cm/s): the reading the model-selection study fits and validates."""
    return SIM_TRACK_WAVELENGTH_CM[gait] * TRAIN_FREQ_HZ


NUMBERS = (
    Reported("TRAIN_FREQ_HZ", "Table 2", "Hz", "setting", "f, held constant during training"),
    Reported("TRAIN_AMPLITUDE_RAD", "Table 2", "rad", "setting", "U_i, held constant during training"),
    Reported("DISCOUNT_GAMMA", "Table 2", "-", "setting", "gamma"),
    Reported("KL_DELTA", "Table 2", "-", "setting", "delta"),
    Reported("POLICY_HIDDEN", "Sec. 3.3", "neurons", "setting", "MLP with 2 layers (64 neurons per hidden layer)"),
    Reported("FORCE_TARGETS_N", "Sec. 5.1, Fig. 5", "N", "setting", "force targets F_d from 1.8 N, 3.0 N, to 4.2 N"),
    Reported(
        "SIM_TRACK_WAVELENGTH_CM", "Sec. 5.1, Fig. 5b", "cm", "sim", "fin trajectories: wavelength 12.2 / 24.5 / 38 cm"
    ),
    Reported("SIM_RATIO_ANG_SUB", "Sec. 5.1", "-", "sim", "ratio anguilliform to sub-carangiform 0.5"),
    Reported("SIM_RATIO_SUB_CAR", "Sec. 5.1", "-", "sim", "ratio sub-carangiform to carangiform 0.6"),
    Reported(
        "HW_TRACK_WAVELENGTH_CM", "Sec. 5.2, Fig. 6b", "cm", "hw", "fin trajectories on the robot: 13 / 24 / 40 cm"
    ),
    Reported("HW_RATIO_ANG_SUB", "Sec. 5.2", "-", "hw", "ratio of lambda_1 and lambda_2 0.54"),
    Reported("HW_RATIO_SUB_CAR", "Sec. 5.2", "-", "hw", "from lambda_2 to lambda_3 0.6"),
    Reported(
        "HW_MEAN_COMBINED_FORCE_N", "Sec. 5.2, Fig. 6c", "N", "hw", "average combined force around 1.7, 2.9, 4.1 N"
    ),
    Reported(
        "HW_MEAN_THRUST_ANG_N", "Fig. 4", "N", "hw", "mean thrust Fx of the anguilliform gait (read off the figure)"
    ),
    Reported("FREQS_HZ", "Sec. 6, Table 1, Fig. 8", "Hz", "setting", "four tail-beat frequencies"),
    Reported(
        "SPEED_RANGE_CM_S",
        "Sec. 6.1, Fig. 8",
        "cm/s",
        "hw",
        "speeds 12 - 17, 22.5 (0.7 Hz) - 36 (1.6 Hz), 30 - 45 cm/s",
    ),
    Reported(
        "SPEED_RANGE_FREQS_HZ", "Sec. 6.1", "Hz", "hw", "the sub-carangiform's 22.5 cm/s at 0.7 Hz, 36 cm/s at 1.6 Hz"
    ),
    Reported("TABLE1_COT_PRINTED", "Table 1", "x10^2 J/m (as printed)", "hw", "cost of transport"),
    Reported("TABLE1_COTU_PRINTED", "Table 1", "x10^2 J/rad (as printed)", "hw", "cost of turning"),
    Reported("TURN_OFFSETS_RAD", "Sec. 6.2", "rad", "setting", "constant deviation D_i = [0.0, 0.3, 0.3, 0.3] rad"),
    Reported("TURN_MAX_DEG_S", "Sec. 6.2, Fig. 8", "deg/s", "hw", "maximum turning rates 25, 57 (at 1.3 Hz), 45 deg/s"),
    Reported("TURN_SUB_PEAK_FREQ_HZ", "Sec. 6.2", "Hz", "hw", "sub-carangiform maximum at 1.3 Hz"),
    Reported("TURN_CAR_RANGE_DEG_S", "Sec. 6.2", "deg/s", "hw", "carangiform steering rates from 40 to 45 deg/s"),
    Reported("BACKWARD_SPEED_CM_S", "Sec. 6.3, Fig. 9", "cm/s", "hw", "backward mode, average speed of 8 cm/s"),
    Reported("LI_2011_SPEEDS_CM_S", "Sec. 7", "cm/s", "hw", "Li et al. (2011): averaged speeds 17, 21, 22 cm/s"),
)


def value(name: str):
    """The value of a :data:`NUMBERS` entry by its attribute name."""
    if name not in {n.name for n in NUMBERS}:
        raise KeyError(f"no reported number {name!r}")
    return globals()[name]


def numbers_table():
    """:data:`NUMBERS` as a DataFrame: name, value, unit, where, measured, the paper's words."""
    import pandas as pd

    return pd.DataFrame(
        [
            {
                "name": n.name,
                "value": _fmt(value(n.name)),
                "unit": n.unit,
                "where": n.where,
                "measured": n.measured,
                "paper's words": n.words,
            }
            for n in NUMBERS
        ]
    )


def _fmt(v) -> str:
    if isinstance(v, dict):
        return "; ".join(f"{k}: {_fmt(x)}" for k, x in v.items())
    if isinstance(v, tuple):
        return " / ".join(_fmt(x) for x in v)
    return f"{v:g}"
