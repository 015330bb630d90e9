"""Argument types and shared options of every bcfrepl command line.

The top-level command line (:mod:`bcfrepl.cli`) and the command lines of the packages
(``bcfrepl.<package>.cli``) take these from here, so no package's CLI imports
:mod:`bcfrepl.cli` and :mod:`bcfrepl.cli` imports nothing back. Every check raises
:class:`~bcfrepl.errors.UsageError` (one line naming the argument, exit code 2).
"""

from __future__ import annotations

import json
import math

from .errors import UsageError


def floats(text: str, what: str) -> list[float]:
    """'0.5' -> [0.5]; '0.5,0.6' -> [0.5, 0.6]; finite numbers only (``what`` names the option)."""
    try:
        vals = [float(x) for x in str(text).split(",") if x.strip() != ""]
    except ValueError:
        raise UsageError(f"--{what}: expected a number or a comma-separated list, got {text!r}") from None
    if not vals or not all(math.isfinite(v) for v in vals):
        raise UsageError(f"--{what}: expected finite numbers, got {text!r}")
    return vals


def resolve_params(spec: str, fluid: str | None = None, sets: list[str] | None = None):
    """The parameter set named by --params, with --fluid and --set KEY=VALUE applied."""
    from .params import FLUID_MODELS, load_params

    try:
        p = load_params(spec)
    except (ValueError, KeyError) as e:
        raise UsageError(f"--params: {e}") from None
    if fluid is not None:
        if fluid not in FLUID_MODELS:
            raise UsageError(f"--fluid: must be one of {' | '.join(FLUID_MODELS)}, got {fluid!r}")
        p = p.replace(fluid_model=fluid)
    for item in sets or []:
        if "=" not in item:
            raise UsageError(f"--set: expected KEY=VALUE, got {item!r}")
        k, v = item.split("=", 1)
        try:
            value = json.loads(v)
        except json.JSONDecodeError:
            value = v
        try:
            p = p.replace(**{k.strip(): value})
        except (KeyError, ValueError, TypeError) as e:
            raise UsageError(f"--set: {e}") from None
    return p


def add_params_args(parser) -> None:
    """--params, --fluid and --set, shared by every command that simulates."""
    parser.add_argument(
        "--params", default="default", help="parameter set: default | calibrated | uncalibrated | FILE.json"
    )
    parser.add_argument("--fluid", default=None, help="fluid model: quasisteady | ebt | inertia (default: the set's)")
    parser.add_argument(
        "--set",
        action="append",
        metavar="KEY=VALUE",
        help="override one parameter, e.g. --set big_head_mass_kg=0.45 (repeatable)",
    )


def emit(result: dict, as_json: bool, width: int = 28) -> None:
    """Print a result dict: one JSON object, or one aligned `key value` line per entry."""
    if as_json:
        print(json.dumps(result, allow_nan=True))
    else:
        for k, v in result.items():
            print(f"{k:{width}s} {v}")
