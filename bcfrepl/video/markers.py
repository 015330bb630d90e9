"""Marker colours and the ``--markers`` option: named HSV windows, any window, blobs of any hue."""

from __future__ import annotations

#: marker colours: HSV windows in OpenCV's ranges (H 0 - 180, S and V 0 - 255)
NAMED_HSV = {
    "red": (((0, 130, 70), (7, 255, 255)), ((173, 130, 70), (180, 255, 255))),
    "orange": (((8, 130, 100), (20, 255, 255)),),
    "yellow": (((21, 110, 100), (35, 255, 255)),),
    "green": (((45, 110, 60), (85, 255, 255)),),
    "cyan": (((86, 100, 70), (95, 255, 255)),),
    "blue": (((96, 130, 60), (125, 255, 255)),),
    "magenta": (((140, 100, 70), (172, 255, 255)),),
    "white": (((0, 0, 200), (180, 45, 255)),),
    "black": (((0, 0, 0), (180, 255, 45)),),
}


#: ``--markers blobs``: a marker's colour differs from the body's median by more than this
#: (CIE Lab, OpenCV's 8-bit scale; a just noticeable difference is about 2)
BLOB_LAB_DISTANCE = 40.0


def parse_markers(spec: str) -> dict:
    """``--markers``: 'auto' (red head, green fin tip, used when seen), 'off', 'blobs'
    (bright or dark blobs of any hue), or ``head=COLOUR[,tail=COLOUR]`` with a name of
    :data:`NAMED_HSV` or an HSV window ``hsv:H0-H1/S0-S1/V0-V1``; ``tail=none`` for no tail
    marker. Returns TrackConfig fields and a description. ValueError on a bad spec."""
    spec = (spec or "auto").strip()
    if spec in ("auto", "off"):
        return {"markers": spec, "description": "off" if spec == "off" else "head=red,tail=green (when seen)"}
    if spec == "blobs":
        return {"markers": "auto", "blobs": True, "description": "blobs (bright or dark, any hue)"}
    out = {"markers": "auto", "head_windows": (), "tail_windows": ()}
    for part in spec.split(","):
        key, eq, val = part.partition("=")
        key, val = key.strip().lower(), val.strip().lower()
        if not eq or key not in ("head", "tail", "fin"):
            raise ValueError(f"expected auto | off | blobs | head=COLOUR,tail=COLOUR, got {spec!r}")
        field_ = "head_windows" if key == "head" else "tail_windows"
        if val == "none":
            out[field_] = ()
        elif val in NAMED_HSV:
            out[field_] = NAMED_HSV[val]
        elif val.startswith("hsv:"):
            try:
                rng = [tuple(int(x) for x in r.split("-")) for r in val[4:].split("/")]
                if len(rng) != 3 or any(len(r) != 2 or r[0] > r[1] for r in rng):
                    raise ValueError
                lo, hi = tuple(r[0] for r in rng), tuple(r[1] for r in rng)
                if not (0 <= lo[0] and hi[0] <= 180 and 0 <= min(lo[1:]) and max(hi[1:]) <= 255):
                    raise ValueError
            except ValueError:
                raise ValueError(
                    f"{key}: an HSV window is hsv:H0-H1/S0-S1/V0-V1 (H 0-180, S, V 0-255), got {val!r}"
                ) from None
            out[field_] = ((lo, hi),)
        else:
            raise ValueError(
                f"{key}: unknown colour {val!r} (one of {', '.join(NAMED_HSV)}, none, or hsv:H0-H1/S0-S1/V0-V1)"
            )
    out["description"] = spec
    return out
