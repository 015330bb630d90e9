"""The named gaits of the paper as CPG set points shipped in data/gaits/ (Sec. 5.1, 6.3).

A rig run needs a gait without training first. Until trained policies exist, each named
set point comes from a **gait-map search** on a declared parameter set with
:func:`bcfrepl.gaits.evaluate`, exactly as the paper's targets define the gaits:
at f = 1 Hz and U = 0.3 rad (held during training, Table 2), the shared neighbour lag
psi whose mount force F_a (eq. 10b, mean |F| over the last cycle) is closest to the
target F_d of :data:`bcfrepl.paper.FORCE_TARGETS_N` (anguilliform / sub-carangiform /
carangiform). The backward gait (Sec. 6.3) uses the small head and a negative lag (a tail-to-head wave),
the one whose signed F_a (|F| signed by the mean thrust, as the ``thrust_backward``
task reads a negative target) is closest to :data:`BACKWARD_TARGET_N`.

:func:`regenerate` writes one JSON file per gait with its provenance: parameter set name
and digest, the search grid, the criterion, what was reached (and whether the target is
within 5 %: with the uncalibrated defaults the carangiform's target is out of reach, FACTS.md), the date and
the commit. Re-run it after the calibration (``bcfrepl rig gaits --regenerate``).

A gait *file* (``--gait FILE``) has the same layout; a trained policy exports its CPG set
point into one (``psi_rad``, ``freq_hz``, ``amp_rad``, ``offsets_rad``, ``head``,
``provenance``).
"""

from __future__ import annotations

import datetime as _dt
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .. import paper, paths
from ..gaits import Gait
from ..params import RobotParams
from ..provenance import git_commit

GAIT_DIR = paths.DATA / "gaits"
TARGETS_N = dict(paper.FORCE_TARGETS_N)  #: Sec. 5.1, from bcfrepl.paper
BACKWARD_TARGET_N = -1.0
NAMES = tuple(TARGETS_N) + ("backward",)


@dataclass(frozen=True)
class NamedGait:
    name: str
    gait: Gait
    provenance: dict

    def to_json(self) -> dict:
        g = self.gait
        return {
            "name": self.name,
            "psi_rad": list(g.psi_rad),
            "freq_hz": g.freq_hz,
            "amp_rad": list(g.amp_rad),
            "offsets_rad": list(g.offsets_rad),
            "head": g.head,
            "provenance": self.provenance,
        }


def regenerate(
    params: RobotParams, grid_step_rad: float = 0.02, out_dir: Path | None = None, progress: bool = True
) -> dict[str, NamedGait]:
    """Search the lag grid, write data/gaits/NAME.json for the four named gaits; return them."""
    from ..gaits import evaluate

    p = params
    out_dir = Path(out_dir or GAIT_DIR)
    out_dir.mkdir(parents=True, exist_ok=True)
    pos = np.round(np.arange(0.0, np.pi + 1e-9, grid_step_rad), 6)
    neg = -pos[1:][::-1]
    common = {
        "params": p.name,
        "params_digest": p.digest(),
        "freq_hz": 1.0,
        "amp_rad": 0.3,
        "method": "gait-map search, bcfrepl.gaits.evaluate (mount only, EvalConfig defaults)",
        "date": _dt.date.today().isoformat(),
        "commit": git_commit(),
        "generator": "bcfrepl.rig.named_gaits.regenerate",
    }
    res = evaluate([Gait.make(x, 1.0, 0.3, 0.0, "big") for x in pos], p, progress=progress, swim=False)
    fa = np.array([r["mean_force_N"] for r in res])
    out = {}
    for name, target in TARGETS_N.items():
        i = int(np.argmin(np.abs(fa - target)))
        prov = {
            **common,
            "head": "big",
            "target_force_N": target,
            "criterion": "shared lag whose mount F_a (mean |F| over the last cycle) is closest to the target",
            "grid_psi_rad": [float(pos[0]), float(pos[-1]), grid_step_rad],
            "reached_force_N": float(fa[i]),
            "reached_thrust_N": float(res[i]["mean_thrust_N"]),
            "within_5_percent": bool(abs(fa[i] - target) <= 0.05 * target),
            "grid_force_range_N": [float(fa.min()), float(fa.max())],
        }
        out[name] = NamedGait(name, Gait.make(float(pos[i]), 1.0, 0.3, 0.0, "big"), prov)
    res_b = evaluate([Gait.make(x, 1.0, 0.3, 0.0, "small") for x in neg], p, progress=progress, swim=False)
    signed = np.array([r["mean_force_N"] * (1.0 if r["mean_thrust_N"] >= 0 else -1.0) for r in res_b])
    i = int(np.argmin(np.abs(signed - BACKWARD_TARGET_N)))
    prov = {
        **common,
        "head": "small",
        "target_force_N": BACKWARD_TARGET_N,
        "criterion": (
            "negative shared lag whose signed mount F_a (|F| signed by the mean thrust, as the "
            "thrust_backward task) is closest to the target"
        ),
        "grid_psi_rad": [float(neg[0]), float(neg[-1]), grid_step_rad],
        "reached_force_N": float(signed[i]),
        "reached_thrust_N": float(res_b[i]["mean_thrust_N"]),
        "within_5_percent": bool(abs(signed[i] - BACKWARD_TARGET_N) <= 0.05 * abs(BACKWARD_TARGET_N)),
        "grid_force_range_N": [float(signed.min()), float(signed.max())],
    }
    out["backward"] = NamedGait("backward", Gait.make(float(neg[i]), 1.0, 0.3, 0.0, "small"), prov)
    for name, ng in out.items():
        (out_dir / f"{name}.json").write_text(json.dumps(ng.to_json(), indent=2) + "\n")
    return out


def load_gait(spec: str, directory: Path | None = None) -> NamedGait:
    """A named gait (anguilliform | sub-carangiform | carangiform | backward) or a gait JSON file.

    Raises ValueError with a one-line message for an unknown name or a bad file.
    """
    directory = Path(directory or GAIT_DIR)
    if spec in NAMES:
        path = directory / f"{spec}.json"
        if not path.is_file():
            raise ValueError(f"named gait {spec!r}: {path} is missing (run `bcfrepl rig gaits --regenerate`)")
    else:
        path = Path(spec)
        if not path.is_file():
            raise ValueError(f"unknown gait {spec!r}: not one of {', '.join(NAMES)} nor a file")
    try:
        doc = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as e:
        raise ValueError(f"gait file {path}: not valid JSON ({e})") from None
    if not isinstance(doc, dict) or "psi_rad" not in doc:
        raise ValueError(f"gait file {path}: expected an object with at least 'psi_rad'")
    try:
        g = Gait.make(
            doc["psi_rad"],
            doc.get("freq_hz", 1.0),
            doc.get("amp_rad", 0.3),
            doc.get("offsets_rad", 0.0),
            doc.get("head"),
        )
    except (ValueError, TypeError) as e:
        raise ValueError(f"gait file {path}: {e}") from None
    return NamedGait(doc.get("name", path.stem), g, dict(doc.get("provenance", {"file": str(path)})))
