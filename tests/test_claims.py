"""The claim registry (bcfrepl.claims): each claim declared once by id, what counts once follows from
declared relations, one rule for what a fit uses up, the headline's count. No simulation: a study is
made up here with the fields the readers use."""

import dataclasses
import itertools

import pytest

from bcfrepl import claims as C
from bcfrepl import paper, report
from bcfrepl.replication import rows_for

#: the split, frozen: moving a claim between the held-out sets must fail this test
FROZEN_TEST = {
    "rig-thrust-anguilliform",
    "turn-max-anguilliform",
    "turn-max-sub-carangiform",
    "turn-max-carangiform",
    "turn-peak-freq-sub-carangiform",
    "turn-min-carangiform",
    "backward-speed",
    *(f"cotu-{g}-{f:g}" for g in paper.GAITS for f in paper.FREQS_HZ),
}
FROZEN_VALIDATION = {
    *(f"sim-track-{g}" for g in paper.GAITS),
    "sim-ratio-ang-sub",
    "sim-ratio-sub-car",
    *(f"speed-{w}-{g}" for w in ("min", "max") for g in paper.GAITS),
    "speed-growth-sub-carangiform",
    *(f"cot-{g}-{f:g}" for g in paper.GAITS for f in paper.FREQS_HZ if (g, f) != C.POWER_FIT_CELL),
}


def fake_study(per_hz_cm=(20.0, 23.0, 30.0), bend=0.0) -> dict:
    """A study dict with every field a claim reads: speed = per_hz * f (times 1 + bend * (f - 1))."""

    def swim(g, f):
        v = per_hz_cm[paper.GAITS.index(g)] * f * (1 + bend * (f - 1))
        return {
            "speed_cm_s": v,
            "track_wavelength_cm": v / f,
            "body_wavelength_cm": 40.0,
            "cot_J_per_m": 17.0 / (v / 100),
            "power_W": 17.0,
            "mean_force_N": paper.FORCE_TARGETS_N[g],
            "mean_thrust_N": 0.5,
        }

    def turn(g, f):
        rate = 30.0 + 10 * f
        return {"yaw_rate_deg_s": rate, "cotu_J_per_rad": 17.0 / (rate * 3.14159 / 180)}

    by = {
        g: {"straight": [swim(g, f) for f in paper.FREQS_HZ], "turning": [turn(g, f) for f in paper.FREQS_HZ]}
        for g in paper.GAITS
    }
    return {
        "by_gait": by,
        "one_hz": {g: by[g]["straight"][paper.FREQS_HZ.index(1.0)] for g in paper.GAITS},
        "posture": {g: (psi, fd) for g, psi, fd in C.FITTED_TARGETS},
        "psi_rad": {g: psi for g, psi, _ in C.FITTED_TARGETS},
        "lags": {g: {"reached": True} for g in paper.GAITS},
        "backward": {"speed_cm_s": -7.0, "psi_rad": [-0.8]},
    }


def _all_relations():
    """Every combination of the measured relations (speed proportional to f per gait)."""
    for bits in itertools.product((False, True), repeat=len(paper.GAITS)):
        held = {k: True for k in C.ALWAYS}
        held.update({f"speed proportional to f, {g}": b for g, b in zip(paper.GAITS, bits)})
        yield held


def test_every_claim_is_declared_once_with_a_paper_number_a_section_and_observables():
    ids = [c.id for c in C.CLAIMS]
    assert len(ids) == len(set(ids)) == len(C.BY_ID)
    sections = {s.id for s in report.SECTIONS}
    named = {n.name for n in paper.NUMBERS} | {"WAVE_FRACTION_READING"}  # a reported number or a reading
    s = fake_study()
    for c in C.CLAIMS:
        assert c.paper_name in named, c.id
        assert c.section in sections, c.id
        assert c.reads and all(isinstance(o, C.Observable) for o in c.reads), c.id
        assert c.paper_value() == c.paper_value() and c.paper_value() != 0, c.id
        assert isinstance(float(c.read(s)), float), c.id
    with pytest.raises(KeyError, match="no claim"):
        C.claim("a new claim")
    with pytest.raises(ValueError, match="unknown setup"):
        C.Observable("tank", "anguilliform", 1.0, "speed")


def test_the_split_is_frozen_on_ids():
    assert set(C.TEST) == FROZEN_TEST
    assert set(C.VALIDATION) == FROZEN_VALIDATION
    assert C.claim_set(f"cot-{C.POWER_FIT_CELL[0]}-{C.POWER_FIT_CELL[1]:g}") == "fitted"
    assert {C.claim_set(f"rig-force-{g}") for g in paper.GAITS} == {"by construction"}


def test_renaming_a_label_moves_no_claim(monkeypatch):
    s = fake_study()
    before = rows_for(s, "forces+speed")
    renamed = tuple(dataclasses.replace(c, label=f"renamed {i}") for i, c in enumerate(C.CLAIMS))
    monkeypatch.setattr(C, "CLAIMS", renamed)
    monkeypatch.setattr(C, "BY_ID", {c.id: c for c in renamed})
    import bcfrepl.replication as R

    monkeypatch.setattr(R, "CLAIMS", renamed)
    after = rows_for(s, "forces+speed")
    assert [r["quantity"] for r in after] != [r["quantity"] for r in before]
    keep = ("id", "set", "quantity group", "section", "value", "paper")
    assert [{k: r[k] for k in keep} for r in after] == [{k: r[k] for k in keep} for r in before]


@pytest.mark.parametrize("fit_set", [None, "forces", "forces+speed", "paper-sim"])
def test_no_two_held_out_sets_share_an_observable(fit_set):
    for held in _all_relations():
        assert C.shared_observables(fit_set, held) == {}, held
        # and a set takes whole quantities
        q = C.quantities(fit_set, held)
        by: dict = {}
        for i, name in q.items():
            by.setdefault(name, set()).add(C.model_set(i, fit_set, held))
        assert all(len(v) == 1 for v in by.values()), by


def test_a_claim_moved_into_the_other_set_is_caught(monkeypatch):
    moved = tuple(dataclasses.replace(c, set="test") if c.id == "speed-min-carangiform" else c for c in C.CLAIMS)
    monkeypatch.setattr(C, "CLAIMS", moved)
    monkeypatch.setattr(C, "BY_ID", {c.id: c for c in moved})
    shared = C.shared_observables("forces")
    assert shared and all(v == {"validation", "test"} for v in shared.values())


def test_relations_are_measured_per_model():
    held = C.relations_held(fake_study())
    assert all(held[f"speed proportional to f, {g}"] for g in paper.GAITS)
    bent = C.relations_held(fake_study(bend=0.3))  # speed grows faster than f
    assert not any(bent[f"speed proportional to f, {g}"] for g in paper.GAITS)
    assert all(bent[k] for k in C.ALWAYS)


def test_one_rule_for_what_a_fit_uses_up():
    prop = next(h for h in _all_relations() if all(h.values()))
    none = next(h for h in _all_relations() if not any(h[f"speed proportional to f, {g}"] for g in paper.GAITS))
    sub = "sub-carangiform"
    # forces+speed fits the sub-carangiform's 1 Hz swim: with speed proportional to f its whole swim is used up
    used = C.used_up("forces+speed", prop)
    assert {f"sim-track-{sub}", f"speed-min-{sub}", f"speed-max-{sub}", f"cot-{sub}-0.7"} <= used
    # a ratio reading a fitted swim and a held-out one counts for the held-out one only
    assert "sim-ratio-ang-sub" not in used
    q = C.quantities("forces+speed", prop)
    assert q["sim-ratio-ang-sub"] == q["sim-track-anguilliform"] == q["speed-max-anguilliform"]
    # without the relation the other frequencies' speeds stay held out
    assert f"speed-min-{sub}" not in C.used_up("forces+speed", none)
    # the paper-simulation fit uses up both ratios by the same rule (it fits all three swims)
    assert {"sim-ratio-ang-sub", "sim-ratio-sub-car"} <= C.used_up("paper-sim", prop)
    # every fit uses up the power model: CoT cells count for their speeds, CoTu cells for their turns
    assert C.held_out_content("cot-carangiform-1.3", "forces", none) == {
        C.Observable("free swim", "carangiform", 1.3, "speed")
    }
    assert C.quantities("forces", none)["cotu-carangiform-1.3"] == C.quantities("forces", none)["turn-max-carangiform"]


def test_headline_counts_independent_quantities_with_claims_beside():
    s = fake_study()
    held = C.relations_held(s)
    rows = rows_for(s, "forces+speed")
    verdicts = {r["id"]: "reproduced" for r in rows}
    verdicts["speed-max-carangiform"] = "not"
    h = C.headline(verdicts, "forces+speed", held)
    v = h["validation"]
    # the anguilliform's swim, the carangiform's swim, the growth (the frequency ratio): three quantities
    assert v["quantities"]["n"] == 3 and v["quantities"]["partly"] == 1 and v["quantities"]["reproduced"] == 2
    n_val = sum(r["set"] == "validation" for r in rows)
    assert v["n"] == n_val and v["reproduced"] == n_val - 1 and v["not"] == 1
    # one turn per gait, the rig's thrust, the backward swim
    assert h["test"]["quantities"]["n"] == 5 and h["test"]["n"] == len(FROZEN_TEST)
    assert h["fitted"]["n"] == sum(r["set"] == "fitted" for r in rows)
    txt = C.headline_text(h)
    assert "validation: 2 / 1 / 0 of 3 quantities" in txt and f"of {n_val} claims" in txt


def test_growth_is_compared_only_where_the_paper_gives_the_frequencies():
    growth = [c for c in C.CLAIMS if c.id.startswith("speed-growth-")]
    assert [c.gait for c in growth] == list(paper.SPEED_RANGE_FREQS_HZ)
    lo, hi = paper.SPEED_RANGE_CM_S["sub-carangiform"]
    assert growth[0].paper_value() == pytest.approx(hi / lo)
    s = fake_study()
    assert growth[0].read(s) == pytest.approx(max(paper.FREQS_HZ) / min(paper.FREQS_HZ))
    peak = C.claim("turn-peak-freq-sub-carangiform")
    assert peak.paper_value() == paper.TURN_SUB_PEAK_FREQ_HZ and peak.read(s) == max(paper.FREQS_HZ)
    assert C.claim("turn-min-carangiform").paper_value() == paper.TURN_CAR_RANGE_DEG_S[0]
