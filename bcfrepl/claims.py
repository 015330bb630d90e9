"""The claim registry: every claim of the paper the suite compares, declared once, and how the study counts them.

Below both :mod:`bcfrepl.replication` (the paper's numbers beside ours, one row per claim) and
:mod:`bcfrepl.selection` (the model-selection study): both read the claims, their sets, what a
fit uses up and the rule that chooses a model from here. It imports :mod:`bcfrepl.paper` only.

**A claim** (:class:`Claim`, the table :data:`CLAIMS`, by id in :data:`BY_ID`) has an ``id`` (what
every set, section, fit and test keys on; the label is only shown), a label and unit, its gait,
the paper's value by its :mod:`bcfrepl.paper` name, its set (fitted, derived, by construction,
validation, test), its report section, the observables it reads (:class:`Observable`: setup,
gait, frequency, observable) and the function that reads ours from a study
(:func:`bcfrepl.replication.study`).

**What counts once** follows from declarations, not from labels: the exact relations between
observables (:data:`RELATIONS`: a fin track is its swim's speed over f; a CoT cell is power over
speed, a CoTu cell power over yaw rate; every power cell goes through the one power model; a
gait's speed is proportional to f where a model makes it so, measured per model by
:func:`relations_held`) map each claim's observables to canonical ones (:func:`canonical`). A fit
uses up the claims it targets and every claim whose canonical observables it determines
(:func:`used_up`, one rule for every fit set); the claims left that read a shared canonical
observable form one **quantity** (:func:`quantities`, connected components); a set takes whole
quantities (``tests/test_claims.py`` fails when two sets share an observable). :func:`headline`
is the one count of independent quantities (claims beside) that the README, the report and the
model-selection tables show.

The API, small on purpose: :data:`CLAIMS` / :func:`claim` (the registry), :func:`claim_set` (a
claim's declared set), :func:`relations_held` (a study's measured relations), :func:`used_up`,
:func:`model_set` and :func:`quantities` (one model's sets and quantities, given its fit set and
relations), :func:`headline` / :func:`tally` (the count), :data:`FIT_TARGETS` (what each fit set
fits). A new claim is one more :class:`Claim` in its section's function (:func:`_claims` joins
them); its rows, sets, section, quantity and verdicts follow, and the protocol's hash changes with it.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from . import paper

GAITS = paper.GAITS
FREQS_HZ = paper.FREQS_HZ
F1_HZ = paper.TRAIN_FREQ_HZ

#: (gait, shared lag psi in rad, F_d in N): the training targets at the paper's postures
#: (:data:`bcfrepl.paper.WAVE_FRACTION_READING` over three neighbour lags), fitted by the fluid fit
#: (:mod:`bcfrepl.selection.fluid_fit`) and by every fit set of the study
FITTED_TARGETS = tuple(
    (g, 2 * np.pi * paper.WAVE_FRACTION_READING[g] / 3, paper.FORCE_TARGETS_N[g]) for g in paper.GAITS
)
FORCE_TARGETS_N = paper.FORCE_TARGETS_N
#: fit set (b)'s speed: the paper's simulated sub-carangiform fin track at 1 Hz read as a speed
SPEED_TARGET = ("sub-carangiform", paper.sim_speed_1hz_cm_s("sub-carangiform"))
VERDICT_TOLERANCE = 0.2  #: a claim is reproduced within this relative error (bcfrepl.replication.verdict)
POWER_FIT_CELL = ("sub-carangiform", 1.0)  #: (gait, Hz) of the one Table 1 cell the power model is fitted to
#: a relation a model may make exact holds when its ratio varies by at most this much (relative)
RELATION_TOLERANCE = 0.02

SETS = ("fitted", "derived", "by construction", "validation", "test")
HELD_OUT = ("validation", "test")
SETUPS = ("mount", "free swim", "turn", "backward swim", "rig chain", "power model")


# --- observables and claims -------------------------------------------------------------
@dataclass(frozen=True, order=True)
class Observable:
    """One thing a simulation of ours measures: the setup (mount, free swim, turn, backward swim,
    the rig's chain, the power model), the gait, the tail-beat frequency (None: none or all) and
    the observable's name."""

    setup: str
    gait: str
    freq_hz: float | None
    observable: str

    def __post_init__(self):
        if self.setup not in SETUPS:
            raise ValueError(f"unknown setup {self.setup!r}; one of {', '.join(SETUPS)}")

    def key(self) -> str:
        f = "" if self.freq_hz is None else f" {self.freq_hz:g} Hz"
        return f"{self.setup}: {self.gait}{f} {self.observable}".replace(": - ", ": ")


def _straight(s, g):
    return s["by_gait"][g]["straight"]


def _turning(s, g):
    return s["by_gait"][g]["turning"]


def _speed_at(s, g, f):
    return _straight(s, g)[FREQS_HZ.index(f)]["speed_cm_s"]


def _rates(s, g):
    return [abs(r["yaw_rate_deg_s"]) for r in _turning(s, g)]


@dataclass(frozen=True)
class Claim:
    """One claim of the paper, declared once (see the module doc). ``paper_name`` is the
    :mod:`bcfrepl.paper` attribute, ``paper_key`` the index into it, ``paper_of`` what turns that
    entry into the compared number (a reading such as Table 1's x100); ``read`` takes a study and
    returns ours; ``note`` a short computed remark (or None)."""

    id: str
    label: str
    unit: str
    gait: str
    paper_name: str
    set: str
    section: str
    reads: tuple
    read: Callable = field(compare=False, repr=False)
    paper_measured: str = ""
    paper_key: tuple = ()
    paper_of: Callable | None = field(default=None, compare=False, repr=False)
    note: Callable | None = field(default=None, compare=False, repr=False)
    also: str = ""

    def __post_init__(self):
        if self.set not in SETS:
            raise ValueError(f"claim {self.id}: unknown set {self.set!r}")

    def paper_value(self) -> float:
        v = getattr(paper, self.paper_name)  # a reported number (paper.NUMBERS) or a reading (tests/test_claims.py)
        for k in self.paper_key:
            v = v[k]
        return float(self.paper_of(v) if self.paper_of else v)

    @property
    def kind(self) -> str:
        """The row's kind: fitted, derived or held out (by construction, validation and test)."""
        return self.set if self.set in ("fitted", "derived") else "held out"


def _obs(setup, g, f, name):
    return Observable(setup, g, f, name)


def _all_f(setup, g, name):
    return tuple(_obs(setup, g, f, name) for f in FREQS_HZ)


_F1 = f"{F1_HZ:g} Hz"
_FREQS = f"{min(FREQS_HZ):g} - {max(FREQS_HZ):g} Hz"
_X100 = lambda v: round(v * paper.TABLE1_SCALE, 9)  # noqa: E731  (Table 1's x100 reading, paper.TABLE1_SCALE)
_SHORT = {"anguilliform": "ang", "sub-carangiform": "sub", "carangiform": "car"}


def _claims_sec4() -> list:
    """The claims of Sec. 4 (the mount): the force at the posture lag and the trained lag, per gait."""
    out = []
    for g in GAITS:
        out.append(
            Claim(
                f"posture-force-{g}",
                f"F_a at the paper's posture lag (N), {_F1}",
                "N",
                g,
                "FORCE_TARGETS_N",
                "fitted",
                "sec4",
                (_obs("mount", g, F1_HZ, "F_a at the posture lag"),),
                lambda s, g=g: s["posture"][g][1],
                "sim (Sec. 5.1)",
                (g,),
                note=lambda s, g=g: f"psi_q = {s['posture'][g][0]:.3f} rad (Sec. 5.1 wave fraction)",
            )
        )
    for g in GAITS:
        out.append(
            Claim(
                f"trained-lag-{g}",
                "shared lag with F_a = F_d (rad)",
                "rad",
                g,
                "WAVE_FRACTION_READING",
                "derived",
                "sec4",
                (_obs("mount", g, F1_HZ, "trained lag"),),
                lambda s, g=g: s["psi_rad"][g],
                "sim (Sec. 5.1)",
                (g,),
                paper_of=lambda v: 2 * np.pi * v / 3,
                note=lambda s, g=g: (
                    "paper: the posture lag"
                    + (
                        ""
                        if s["lags"][g]["reached"]
                        else f"; F_d unreachable, closest F_a {s['lags'][g]['closest_force_N']:.2f} N"
                    )
                ),
            )
        )
    return out


def _claims_sec5() -> list:
    """The claims of Sec. 5 (sim and rig, 1 Hz): fin-track wavelengths and their ratios, the rig's forces."""
    out = []
    for g in GAITS:
        out.append(
            Claim(
                f"sim-track-{g}",
                f"sim fin-track wavelength (cm), {_F1}",
                "cm",
                g,
                "SIM_TRACK_WAVELENGTH_CM",
                "validation",
                "sec5_1",
                (_obs("free swim", g, F1_HZ, "fin track"),),
                lambda s, g=g: s["one_hz"][g]["track_wavelength_cm"],
                "sim (Sec. 5.1, Fig. 5b)",
                (g,),
                note=lambda s, g=g: f"body wavelength {s['one_hz'][g]['body_wavelength_cm']:.1f} cm",
                also=f"rig (Sec. 5.2, Fig. 6b): {paper.HW_TRACK_WAVELENGTH_CM[g]:g} cm",
            )
        )
    for (a, b), sim_name, hw_name in (
        (("anguilliform", "sub-carangiform"), "SIM_RATIO_ANG_SUB", "HW_RATIO_ANG_SUB"),
        (("sub-carangiform", "carangiform"), "SIM_RATIO_SUB_CAR", "HW_RATIO_SUB_CAR"),
    ):
        out.append(
            Claim(
                f"sim-ratio-{_SHORT[a]}-{_SHORT[b]}",
                f"track wavelength ratio {_SHORT[a]}/{_SHORT[b]}",
                "-",
                "-",
                sim_name,
                "validation",
                "sec5_1",
                (_obs("free swim", a, F1_HZ, "fin track"), _obs("free swim", b, F1_HZ, "fin track")),
                lambda s, a=a, b=b: s["one_hz"][a]["track_wavelength_cm"] / s["one_hz"][b]["track_wavelength_cm"],
                "sim (Sec. 5.1)",
                also=f"rig (Sec. 5.2): {paper.value(hw_name):g}",
            )
        )
    for g in GAITS:
        out.append(
            Claim(
                f"rig-force-{g}",
                "combined force F_c on the rig (N)",
                "N",
                g,
                "HW_MEAN_COMBINED_FORCE_N",
                "by construction",
                "sec5_2",
                (_obs("mount", g, F1_HZ, "F_a of the trained lag"),),
                lambda s, g=g: s["one_hz"][g]["mean_force_N"],
                "rig (Sec. 5.2, Fig. 6c)",
                (g,),
                note=lambda s: "hardware; sim mount",
            )
        )
    out.append(
        Claim(
            "rig-thrust-anguilliform",
            "mean thrust Fx on the mount (N), Fig. 4",
            "N",
            "anguilliform",
            "HW_MEAN_THRUST_ANG_N",
            "test",
            "sec5_2",
            (_obs("mount", "anguilliform", F1_HZ, "Fx of the trained lag"),),
            lambda s: s["one_hz"]["anguilliform"]["mean_thrust_N"],
            "rig (Fig. 4)",
            note=lambda s: "hardware",
        )
    )
    return out


def _claims_sec6_1() -> list:
    """The claims of Sec. 6.1 (straight swimming in the pool): speeds, speed growth, CoT."""
    out = []
    for g in GAITS:
        for which, idx, fn in (("min", 0, min), ("max", 1, max)):
            out.append(
                Claim(
                    f"speed-{which}-{g}",
                    f"speed over {_FREQS} (cm/s), {which}",
                    "cm/s",
                    g,
                    "SPEED_RANGE_CM_S",
                    "validation",
                    "sec6_1",
                    _all_f("free swim", g, "speed"),
                    lambda s, g=g, fn=fn: fn(r["speed_cm_s"] for r in _straight(s, g)),
                    "pool (Sec. 6.1, Fig. 8)",
                    (g, idx),
                    note=(
                        (lambda s, g=g: "speeds " + ", ".join(f"{r['speed_cm_s']:.1f}" for r in _straight(s, g)))
                        if which == "min"
                        else None
                    ),
                )
            )
    for g, (f_lo, f_hi) in paper.SPEED_RANGE_FREQS_HZ.items():  # growth only where the paper gives the frequencies
        out.append(
            Claim(
                f"speed-growth-{g}",
                f"speed growth {f_lo:g} -> {f_hi:g} Hz (x)",
                "-",
                g,
                "SPEED_RANGE_CM_S",
                "validation",
                "sec6_1",
                (_obs("free swim", g, None, f"speed growth {f_lo:g} -> {f_hi:g} Hz"),),
                lambda s, g=g, lo=f_lo, hi=f_hi: _speed_at(s, g, hi) / _speed_at(s, g, lo),
                "pool (Sec. 6.1, Fig. 8)",
                (g,),
                paper_of=lambda v: v[1] / v[0],
                note=lambda s, f_lo=f_lo, f_hi=f_hi: f"the frequency ratio is x{f_hi / f_lo:.2f}",
            )
        )
    for g in GAITS:
        for i, f in enumerate(FREQS_HZ):
            fitted = (g, f) == POWER_FIT_CELL
            out.append(
                Claim(
                    f"cot-{g}-{f:g}",
                    f"CoT (J/m) at {f} Hz",
                    "J/m",
                    g,
                    "TABLE1_COT_PRINTED",
                    "fitted" if fitted else "validation",
                    "sec6_1",
                    (_obs("free swim", g, f, "CoT"),),
                    lambda s, g=g, i=i: _straight(s, g)[i]["cot_J_per_m"],
                    "pool (Table 1)",
                    (g, i),
                    paper_of=_X100,
                    note=lambda s, g=g, i=i: f"text's x1 reading: {paper.TABLE1_COT_PRINTED[g][i]} J/m",
                )
            )
    return out


def _claims_sec6_2_3() -> list:
    """The claims of Sec. 6.2 - 6.3 (turning and backward swimming): turning rates, CoTu, backward speed."""
    out = []
    for g in GAITS:
        out.append(
            Claim(
                f"turn-max-{g}",
                "max turning rate (deg/s), D = [0,.3,.3,.3]",
                "deg/s",
                g,
                "TURN_MAX_DEG_S",
                "test",
                "sec6_2",
                _all_f("turn", g, "yaw rate"),
                lambda s, g=g: max(_rates(s, g)),
                "pool (Sec. 6.2, Fig. 8)",
                (g,),
                note=lambda s, g=g: "rates " + ", ".join(f"{v:.1f}" for v in _rates(s, g)),
            )
        )
    g = "sub-carangiform"
    out.append(
        Claim(
            f"turn-peak-freq-{g}",
            "frequency of the max turning rate (Hz)",
            "Hz",
            g,
            "TURN_SUB_PEAK_FREQ_HZ",
            "test",
            "sec6_2",
            _all_f("turn", g, "yaw rate"),
            lambda s, g=g: FREQS_HZ[int(np.argmax(_rates(s, g)))],
            "pool (Sec. 6.2)",
            note=lambda s, g=g: (
                f"rate at {paper.TURN_SUB_PEAK_FREQ_HZ:g} Hz "
                f"{_rates(s, g)[FREQS_HZ.index(paper.TURN_SUB_PEAK_FREQ_HZ)]:.1f} deg/s"
            ),
        )
    )
    g = "carangiform"
    out.append(
        Claim(
            f"turn-min-{g}",
            "min turning rate (deg/s), D = [0,.3,.3,.3]",
            "deg/s",
            g,
            "TURN_CAR_RANGE_DEG_S",
            "test",
            "sec6_2",
            _all_f("turn", g, "yaw rate"),
            lambda s, g=g: min(_rates(s, g)),
            "pool (Sec. 6.2)",
            (0,),
            note=lambda s: "the range's other end is the max turning rate",
        )
    )
    for g in GAITS:
        for i, f in enumerate(FREQS_HZ):
            out.append(
                Claim(
                    f"cotu-{g}-{f:g}",
                    f"CoTu (J/rad) at {f} Hz",
                    "J/rad",
                    g,
                    "TABLE1_COTU_PRINTED",
                    "test",
                    "sec6_2",
                    (_obs("turn", g, f, "CoTu"),),
                    lambda s, g=g, i=i: _turning(s, g)[i]["cotu_J_per_rad"],
                    "pool (Table 1)",
                    (g, i),
                    paper_of=_X100,
                    note=lambda s, g=g, i=i: f"x1 reading: {paper.TABLE1_COTU_PRINTED[g][i]} J/rad",
                )
            )
    out.append(
        Claim(
            "backward-speed",
            "backward speed (cm/s), small head",
            "cm/s",
            "backward",
            "BACKWARD_SPEED_CM_S",
            "test",
            "sec6_3",
            (_obs("backward swim", "backward", F1_HZ, "speed"),),
            lambda s: -s["backward"]["speed_cm_s"],
            "pool (Sec. 6.3, Fig. 9)",
            note=lambda s: f"psi = {s['backward']['psi_rad'][0]:.3f} rad",
        )
    )
    return out


def _claims() -> tuple:
    """Every claim, section by section, in the replication table's order."""
    return tuple([*_claims_sec4(), *_claims_sec5(), *_claims_sec6_1(), *_claims_sec6_2_3()])


#: every claim, in the replication table's order
CLAIMS: tuple = _claims()
BY_ID: dict = {c.id: c for c in CLAIMS}
assert len(BY_ID) == len(CLAIMS), "claim ids must be unique"
VALIDATION = tuple(c.id for c in CLAIMS if c.set == "validation")
TEST = tuple(c.id for c in CLAIMS if c.set == "test")


def claim(claim_id: str) -> Claim:
    """The claim of an id (KeyError with the known ids' count otherwise)."""
    try:
        return BY_ID[claim_id]
    except KeyError:
        raise KeyError(f"no claim {claim_id!r} (the registry has {len(BY_ID)})") from None


def claim_set(claim_id: str) -> str:
    """The declared set of a claim (fitted, derived, by construction, validation, test)."""
    return claim(claim_id).set


# --- relations between observables ---------------------------------------------------------
POWER = Observable("power model", "-", None, "servo idle current")
#: the declared relations: name -> what it says. ``always`` ones hold by definition; the rest are
#: measured per model (:func:`relations_held`)
RELATIONS = {
    "fin track = speed / f": "always: a swim's fin track (distance per tail beat) is its speed over f",
    "CoT = power / speed": "always: a CoT cell is its swim's input power over its speed",
    "CoTu = power / yaw rate": "always: a CoTu cell is its turn's input power over its yaw rate",
    "one power model": "always: every power cell goes through the one power model (its idle current fitted)",
    **{
        f"speed proportional to f, {g}": f"measured per model: the {g}'s speed over f varies by at most "
        f"{RELATION_TOLERANCE:.0%} over {_FREQS} (then its speeds are one level and its growth the frequency ratio)"
        for g in GAITS
    },
}
ALWAYS = tuple(k for k, v in RELATIONS.items() if v.startswith("always"))


def relations_held(s: dict) -> dict:
    """Which measured relations of :data:`RELATIONS` hold in a study: ``{name: bool}`` (the speed
    of a gait over f within :data:`RELATION_TOLERANCE` of its mean), with the always-true ones."""
    out = {k: True for k in ALWAYS}
    for g in GAITS:
        per_hz = np.array([r["speed_cm_s"] / f for r, f in zip(_straight(s, g), FREQS_HZ)])
        m = float(np.mean(per_hz))
        out[f"speed proportional to f, {g}"] = bool(
            m > 0 and np.all(np.isfinite(per_hz)) and float(np.max(np.abs(per_hz / m - 1))) <= RELATION_TOLERANCE
        )
    return out


def canonical(o: Observable, held: dict | None = None) -> frozenset:
    """The canonical observables behind ``o`` under the relations that hold (``held``, from
    :func:`relations_held`; None: only the always-true ones)."""
    held = {k: True for k in ALWAYS} if held is None else held
    if o.observable == "fin track":
        return canonical(Observable("free swim", o.gait, o.freq_hz, "speed"), held)
    if o.observable == "CoT":
        return frozenset({POWER}) | canonical(Observable("free swim", o.gait, o.freq_hz, "speed"), held)
    if o.observable == "CoTu":
        return frozenset({POWER, Observable("turn", o.gait, o.freq_hz, "yaw rate")})
    prop = held.get(f"speed proportional to f, {o.gait}", False)
    if o.setup == "free swim" and o.observable == "speed" and prop:
        return frozenset({Observable("free swim", o.gait, None, "speed level")})
    if o.setup == "free swim" and o.observable.startswith("speed growth"):
        if prop:  # the growth is the frequency ratio, the same for every gait where it holds
            return frozenset({Observable("free swim", "-", None, "speed growth = frequency ratio")})
        lo, hi = paper.SPEED_RANGE_FREQS_HZ[o.gait]
        return frozenset(Observable("free swim", o.gait, f, "speed") for f in (lo, hi))
    return frozenset({o})


def canonical_reads(c: Claim, held: dict | None = None) -> frozenset:
    out: frozenset = frozenset()
    for o in c.reads:
        out |= canonical(o, held)
    return out


# --- fits and what they use up -----------------------------------------------------------------
def _list_N(d: dict) -> str:
    return " / ".join(f"{v:.1f}" for v in d.values())


FIT_SETS = {
    "forces": f"F_a at the three posture lags ({_list_N(FORCE_TARGETS_N)} N)",
    "forces+speed": f"those forces and the sub-carangiform's free speed at 1 Hz ({SPEED_TARGET[1]:g} cm/s)",
}
_POSTURE = tuple(f"posture-force-{g}" for g in GAITS)
_POWER_CELL = f"cot-{POWER_FIT_CELL[0]}-{POWER_FIT_CELL[1]:g}"
#: the claims each fit set targets (besides the power model's Table 1 cell, :data:`POWER_FIT`): its
#: paper numbers are fitted; ``None`` (another set, e.g. the two-coefficient calibration) fits the forces
FIT_TARGETS = {
    "forces": _POSTURE,
    "forces+speed": _POSTURE + ("sim-track-sub-carangiform",),
    "paper-sim": _POSTURE + tuple(f"sim-track-{g}" for g in GAITS),
}
#: the power model's fit: its target cell and the one observable it determines
POWER_FIT = {"targets": (_POWER_CELL,), "determines": (POWER,)}
#: the held-out claims each fit set targets (kept for the protocol's record)
ABSORBED = {fs: tuple(i for i in ids if BY_ID[i].set != "fitted") for fs, ids in FIT_TARGETS.items()}


def fitted_observables(fit_set: str | None, held: dict | None = None) -> frozenset:
    """The canonical observables a fit set (and the power fit) determines: those its targets read."""
    out = frozenset(POWER_FIT["determines"])
    for i in FIT_TARGETS.get(fit_set or "forces", FIT_TARGETS["forces"]):
        out |= canonical_reads(BY_ID[i], held)
    return out


def used_up(fit_set: str | None, held: dict | None = None) -> frozenset:
    """The one rule for what a fit uses up: the claims it targets (the power model's cell
    included) and every claim all of whose canonical observables it determines."""
    det = fitted_observables(fit_set, held)
    targets = set(FIT_TARGETS.get(fit_set or "forces", FIT_TARGETS["forces"])) | set(POWER_FIT["targets"])
    return frozenset(c.id for c in CLAIMS if c.id in targets or canonical_reads(c, held) <= det)


def model_set(claim_id: str, fit_set: str | None, held: dict | None = None) -> str:
    """A claim's set for one model: ``fitted`` when that model's fit used it up, else its declared set."""
    c = claim(claim_id)
    if c.set in ("fitted", "derived", "by construction"):
        return c.set
    return "fitted" if claim_id in used_up(fit_set, held) else c.set


def held_out_content(claim_id: str, fit_set: str | None, held: dict | None = None) -> frozenset:
    """The canonical observables of a claim that the model's fit did not determine."""
    return canonical_reads(claim(claim_id), held) - fitted_observables(fit_set, held)


def quantities(fit_set: str | None, held: dict | None = None, ids=None) -> dict:
    """``{claim id: quantity name}`` for the held-out claims (of ``ids``, default all) a model
    leaves: claims whose held-out observables overlap form one quantity (connected components);
    its name lists the setups and gaits of its observables."""
    ids = [c.id for c in CLAIMS] if ids is None else list(ids)
    keep = [i for i in ids if model_set(i, fit_set, held) in HELD_OUT]
    content = {i: held_out_content(i, fit_set, held) for i in keep}
    parent = {i: i for i in keep}

    def find(x):
        while parent[x] != x:
            parent[x] = parent[parent[x]]
            x = parent[x]
        return x

    owner: dict = {}
    for i in keep:
        for o in content[i]:
            if o in owner:
                parent[find(i)] = find(owner[o])
            else:
                owner[o] = i
    comp: dict = {}
    for i in keep:
        comp.setdefault(find(i), []).append(i)
    out = {}
    for members in comp.values():
        obs = sorted(set().union(*(content[i] for i in members)))
        name = _quantity_name(obs)
        for i in members:
            out[i] = name
    return out


def _quantity_name(obs) -> str:
    """A quantity's name: its observables' setups with their gaits (``free swim: anguilliform + sub-carangiform``)."""
    if any(o.observable == "speed growth = frequency ratio" for o in obs):
        return "free swim: speed growth = frequency ratio"
    by: dict = {}
    for o in obs:
        by.setdefault(o.setup, []).append(o.gait)
    return "; ".join(f"{s}: {' + '.join(dict.fromkeys(g for g in gs if g != '-'))}" for s, gs in by.items())


def shared_observables(fit_set: str | None, held: dict | None = None) -> dict:
    """``{observable key: sets}`` for the held-out observables read by claims of more than one
    held-out set (empty when a set takes whole quantities)."""
    by: dict = {}
    for c in CLAIMS:
        s = model_set(c.id, fit_set, held)
        if s not in HELD_OUT:
            continue
        for o in held_out_content(c.id, fit_set, held):
            by.setdefault(o.key(), set()).add(s)
    return {k: v for k, v in by.items() if len(v) > 1}


def quantity_verdict(verdicts) -> str:
    """One verdict for a quantity from its claims' verdicts: 'reproduced' when every claim is,
    'not' when none is reproduced or partly, 'partly' otherwise."""
    v = list(verdicts)
    if v and all(x == "reproduced" for x in v):
        return "reproduced"
    if any(x in ("reproduced", "partly") for x in v):
        return "partly"
    return "not"


def tally(sets: dict, groups: dict, verdicts: dict, rel_errors: dict | None = None) -> dict:
    """The one count behind every headline: ``{claim: set}``, ``{claim: quantity}`` (held-out
    claims only) and ``{claim: verdict}`` to, per held-out set, its quantities (each with
    :func:`quantity_verdict` of its claims) and its claims beside; the fitted claims apart.
    Returns ``{set: {"n", "reproduced", "partly", "not", "median_rel_error", "quantities": {"n",
    "reproduced", "partly", "not", "verdicts": {name: verdict}}}, "fitted": {"n", ...}}``."""
    out = {}
    kinds = ("reproduced", "partly", "not")
    for s in HELD_OUT:
        ids = [i for i in verdicts if sets.get(i) == s and groups.get(i)]
        v = [verdicts[i] for i in ids]
        by: dict = {}
        for i in ids:
            by.setdefault(groups[i], []).append(verdicts[i])
        qv = {name: quantity_verdict(xs) for name, xs in by.items()}
        rel = [rel_errors[i] if math.isfinite(rel_errors[i]) else math.inf for i in ids] if rel_errors else []
        out[s] = {
            "n": len(ids),
            **{k: v.count(k) for k in kinds},
            "median_rel_error": float(np.median(rel)) if rel else float("nan"),
            "quantities": {"n": len(qv), **{k: sum(x == k for x in qv.values()) for k in kinds}, "verdicts": qv},
        }
    fitted = [verdicts[i] for i in verdicts if sets.get(i) == "fitted"]
    out["fitted"] = {"n": len(fitted), **{k: fitted.count(k) for k in kinds}}
    return out


def headline(verdicts: dict, fit_set: str | None, held: dict | None = None, rel_errors: dict | None = None) -> dict:
    """The headline of one model: :func:`tally` over its own sets (:func:`model_set`) and
    independent quantities (:func:`quantities`) under its fit set and the relations its study
    makes exact (``held``). ``verdicts``: ``{claim id: verdict}``; ``rel_errors``: ``{claim id:
    relative error}`` for the median."""
    q = quantities(fit_set, held, verdicts)
    sets = {i: model_set(i, fit_set, held) for i in verdicts}
    return tally(sets, q, verdicts, rel_errors)


def headline_text(h: dict) -> str:
    """``q reproduced / partly / not of n quantities (claims ... of n)`` per held-out set, one line."""
    parts = []
    for s in HELD_OUT:
        x = h[s]
        q = x["quantities"]
        parts.append(
            f"{s}: {q['reproduced']} / {q['partly']} / {q['not']} of {q['n']} quantities "
            f"({x['reproduced']} / {x['partly']} / {x['not']} of {x['n']} claims)"
        )
    return "; ".join(parts)


def registry_record() -> dict:
    """The registry as plain data (what the protocol hash covers): each claim's id, label, unit,
    gait, paper name and key, its paper value, set, section, observables; the relations; the fits."""
    return {
        "claims": [
            {
                "id": c.id,
                "label": c.label,
                "unit": c.unit,
                "gait": c.gait,
                "paper": [c.paper_name, *c.paper_key],
                "paper_value": c.paper_value(),
                "set": c.set,
                "section": c.section,
                "reads": [o.key() for o in c.reads],
            }
            for c in CLAIMS
        ],
        "relations": RELATIONS,
        "relation_tolerance": RELATION_TOLERANCE,
        "fit_targets": {k: list(v) for k, v in FIT_TARGETS.items()},
        "power_fit": {"targets": list(POWER_FIT["targets"]), "determines": [o.key() for o in POWER_FIT["determines"]]},
        "grouping": "held-out claims whose canonical observables (after the relations that hold) overlap form one "
        "quantity; a fit uses up its targets and every claim all of whose canonical observables it determines",
        "quantity_verdict": "reproduced when every claim is, not when none is reproduced or partly, else partly",
    }


# --- families and presets -------------------------------------------------------------------
#: the fluid model families of the study, by name (their free parameters: :data:`bcfrepl.selection.design.FAMILIES`)
FAMILY_NAMES = ("inertia", "quasisteady", "ebt", "quasisteady+robot", "ebt+robot")


def preset_name(family: str, fit_set: str) -> str:
    """The name a selected set is known by: ``calibrated-<family>`` or ``calibrated-<family>-speed``."""
    return f"calibrated-{family}" + ("-speed" if fit_set == "forces+speed" else "")


def fit_set_of(name: str) -> str | None:
    """The fit set behind a preset name of :func:`preset_name` (``paper-sim`` for
    ``calibrated-<family>-sim``; None for any other set)."""
    for fam in FAMILY_NAMES:
        if name == f"calibrated-{fam}-sim":
            return "paper-sim"
        for fs in FIT_SETS:
            if name == preset_name(fam, fs):
                return fs
    return None


# --- the rule ---------------------------------------------------------------------------------
def _fractions(v: dict) -> tuple[float, float]:
    """(validation quantities reproduced, validation claims reproduced), each as a fraction of its set."""
    q = v.get("quantities")
    fq = q["reproduced"] / q["n"] if q and q["n"] else float("nan")
    fc = v["reproduced"] / v["n"] if v.get("n") else 0.0
    return (fc if not math.isfinite(fq) else fq), fc


def choose_default(candidates: list[dict]) -> dict:
    """The default among candidates ``{"name", "checks": {...: bool}, "validation": {"n",
    "reproduced", "median_rel_error", "quantities": {"n", "reproduced", ...}}}`` (the protocol's
    rule, :func:`bcfrepl.selection.design.protocol`): among those passing every check, the largest
    *fraction* of validation quantities reproduced (fit sets leave different numbers of claims held
    out), then the largest fraction of validation claims, then the lower median error, then the
    name; if none passes every check, most checks passed first. Returns ``{"name", "all_checks_passed", "reason"}``."""
    if not candidates:
        raise ValueError("no candidates to choose from")

    def key(c):
        med = c["validation"]["median_rel_error"]
        fq, fc = _fractions(c["validation"])
        return (
            -sum(bool(v) for v in c["checks"].values()),
            -fq,
            -fc,
            med if math.isfinite(med) else math.inf,
            c["name"],
        )

    passing = [c for c in candidates if all(c["checks"].values())]
    pool = passing or candidates
    best = min(pool, key=key)
    v = best["validation"]
    q = v.get("quantities")
    qs = f"{q['reproduced']} of {q['n']} validation quantities, " if q else ""
    score_txt = f"{qs}{v['reproduced']} of {v['n']} claims within 20 %, median error {v['median_rel_error']:.0%}"
    if passing:
        reason = (
            f"best validation score ({score_txt}) among the {len(passing)} candidate(s) passing every physical check"
        )
    else:
        failed = [k for k, ok in best["checks"].items() if not ok]
        reason = (
            f"no candidate passes every physical check; this one passes the most (fails: {', '.join(failed)}) "
            f"and has the best validation score among those ({score_txt})"
        )
    return {"name": best["name"], "all_checks_passed": bool(passing), "reason": reason}
