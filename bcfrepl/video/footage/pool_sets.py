"""The pool generator's declared sets and their seeds: random clips, scenes without blue water."""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from .pool_render import render
from .pool_scene import FLOOR_BODY_BGR, Scene, default_duration_s
from .pool_swimmer import Swimmer, random_swimmer


@dataclass(frozen=True)
class ClipSet:
    """A declared, seeded set of random clips: clip i draws its swimmer and its nuisances from
    ``seed * 1000 + i``."""

    seed: int
    n: int
    width_px: int = 960
    height_px: int = 540
    markers: bool | None = None
    scene: dict = field(default_factory=dict)

    def clip(self, i: int) -> tuple[Swimmer, Scene]:
        rng = np.random.default_rng(self.seed * 1000 + i)
        sw = random_swimmer(rng, self.markers)
        sc = Scene(
            width_px=self.width_px,
            height_px=self.height_px,
            duration_s=default_duration_s(sw),
            seed=self.seed * 1000 + i,
        )
        return sw, replace(sc, **self.scene)


#: how each floor is lit and filmed in a ``SceneSet`` (Scene fields)
FLOOR_SCENE = {
    "blue_tiles": {},
    "grey": {"caustics": 0.10},
    "white_tiles": {"caustics": 0.08, "glints": 16},
    "green": {"caustics": 0.06, "ripple_px": 0.6, "glints": 8},
    "turbid": {"caustics": 0.04, "ripple_px": 0.5, "glints": 6},
    "backlit": {"caustics": 0.03, "ripple_px": 0.3, "glints": 0, "uneven_light": 0.15},
    "dark": {"caustics": 0.15, "glints": 8},
}


#: the recipes of a ``SceneSet``, clip i takes recipe i mod len: floor, body kind, tone (see
#: FLOOR_BODY_BGR), markers (None: none; else head, tail colours) and the scene's nuisances.
#: Together they cover every floor, every nuisance, grayscale, a light robot-like chain on dark
#: water, a back-lit dark-on-light continuous body, station holding, a translucent fin and a
#: shadow. Recipes are only ever appended, so a set's first clips stay what they were.
SCENE_RECIPES = (
    {"floor": "grey", "kind": "continuous", "tone": "dark"},
    {"floor": "grey", "kind": "chain", "tone": "colour", "scene": {"exposure_drift": 0.2}},
    {"floor": "white_tiles", "kind": "continuous", "tone": "mid"},
    {"floor": "white_tiles", "kind": "chain", "tone": "dark", "scene": {"occluder": "wall"}},
    {"floor": "green", "kind": "continuous", "tone": "colour"},
    {"floor": "green", "kind": "chain", "tone": "dark", "scene": {"second_swimmer": True}},
    {"floor": "turbid", "kind": "continuous", "tone": "dark"},
    {"floor": "turbid", "kind": "continuous", "tone": "light", "scene": {"exposure_drift": 0.2}},
    {"floor": "backlit", "kind": "continuous", "tone": "dark", "scene": {"grayscale": True, "vignette": 0.6}},
    {
        "floor": "backlit",
        "kind": "continuous",
        "tone": "mid",
        "scene": {"grayscale": True, "station_holding": True, "surge_cm": 2.0, "margin_cm": 3.0},  # a close-up
    },
    {"floor": "backlit", "kind": "chain", "tone": "dark", "scene": {"occluder": "hand"}},
    {"floor": "dark", "kind": "chain", "tone": "light", "robot_like": True},
    {"floor": "dark", "kind": "continuous", "tone": "light", "scene": {"second_swimmer": True}},
    {"floor": "grey", "kind": "continuous", "tone": "light", "scene": {"occluder": "hand", "grayscale": True}},
    {
        "floor": "white_tiles",
        "kind": "continuous",
        "tone": "colour",
        "markers": ("red", "green"),
        "scene": {"exposure_drift": 0.15, "second_swimmer": True},
    },
    {"floor": "blue_tiles", "kind": "continuous", "tone": "mid", "scene": {"occluder": "wall", "exposure_drift": 0.2}},
    {
        "floor": "dark",
        "kind": "chain",
        "tone": "colour",
        "robot_like": True,
        "scene": {"station_holding": True, "surge_cm": 1.5},
    },
    {"floor": "green", "kind": "continuous", "tone": "dark", "scene": {"occluder": "wall", "grayscale": True}},
    {"floor": "turbid", "kind": "chain", "tone": "dark", "scene": {"occluder": "hand", "haze": 0.6}},
    {
        "floor": "backlit",
        "kind": "continuous",
        "tone": "dark",
        "scene": {
            "exposure_drift": 0.2,
            "vignette": 0.4,
            "station_holding": True,
            "surge_cm": 3.0,
            "second_swimmer": True,
        },
    },
    # a back-lit body with a translucent fin, monochrome (as high-speed flow-tank footage)
    {"floor": "backlit", "kind": "continuous", "tone": "dark", "scene": {"fin_opacity": 0.55, "grayscale": True}},
    # a sunlit shallow pool: the swimmer's soft shadow on white tiles
    {"floor": "white_tiles", "kind": "continuous", "tone": "dark", "scene": {"shadow_cm": 12.0}},
)


@dataclass(frozen=True)
class SceneSet:
    """A declared, seeded set of clips of the scenes without blue water (and their nuisances):
    clip i follows ``SCENE_RECIPES[i % len]``; its swimmer is drawn as ``random_swimmer`` draws
    (from ``seed * 1000 + i``), then given the recipe's body kind, a colour of its floor's tone
    and the recipe's markers; 3 - 4 tail beats (``default_duration_s(sw, cycles=3.6)``)."""

    seed: int
    n: int = len(SCENE_RECIPES)
    width_px: int = 800
    height_px: int = 450
    scene: dict = field(default_factory=dict)  #: Scene fields that override every clip's

    def recipe(self, i: int) -> dict:
        return SCENE_RECIPES[i % len(SCENE_RECIPES)]

    def clip(self, i: int) -> tuple[Swimmer, Scene]:
        rec = self.recipe(i)
        seed = self.seed * 1000 + i
        rng = np.random.default_rng(seed)
        sw = random_swimmer(rng, markers=False)
        tones = FLOOR_BODY_BGR[rec["floor"]][rec["tone"]]
        kw = {"kind": rec["kind"], "body_bgr": tuple(int(v) for v in tones[int(rng.integers(len(tones)))])}
        if rec.get("robot_like"):  # a slim rigid-link robot with a long head, as ours
            L = sw.body_length_cm
            kw.update(
                head_length_cm=0.27 * L, max_width_cm=0.11 * L, peduncle_frac=0.55, n_links=int(rng.integers(3, 6))
            )
        if rec.get("markers"):
            kw.update(head_marker=rec["markers"][0], tail_marker=rec["markers"][1])
        sw = replace(sw, **kw)
        sc = Scene(
            width_px=self.width_px,
            height_px=self.height_px,
            duration_s=default_duration_s(sw, cycles=3.6),
            seed=seed,
            floor=rec["floor"],
            **FLOOR_SCENE[rec["floor"]],
        )
        sc = replace(sc, **rec.get("scene", {}))
        if sc.station_holding:  # no travel to limit: the 3.6 beats
            sc = replace(sc, duration_s=3.6 / sw.freq_hz)
        return sw, replace(sc, **self.scene)

    def clips(self) -> list[tuple[Swimmer, Scene]]:
        return [self.clip(i) for i in range(self.n)]

    def render(self, workdir) -> list[tuple[Path, dict]]:
        """Draw every clip into ``workdir`` (``scenes_s{seed}_{i:02d}.mp4`` + .json); returns
        (path, sidecar document) per clip; the document's ``truth`` is ``scene_truth``."""
        d = Path(workdir)
        d.mkdir(parents=True, exist_ok=True)
        out = []
        for i in range(self.n):
            sw, sc = self.clip(i)
            f = d / f"scenes_s{self.seed}_{i:02d}.mp4"
            out.append((f, render(sw, sc, f)))
        return out


#: the seed sets. ``ClipSet`` (blue tiles): TUNE is what the analysis was tuned on; TEST is the
#: held-out set the tests and the docs' table check. Seeds 2 and 3 were earlier held-out sets,
#: each run once: seed 2 found markers taken from glints, seed 3 a head/tail swap and bent fins'
#: tips (both then worked on with the tuning set), so both are spent and seed 4 took their place.
TUNE_SEED = 1


TEST_SEED = 4


#: ``SceneSet`` (the floors without blue, the nuisances): SCENES_TUNE_SEED may be tuned on;
#: SCENES_TEST_SEED is held out (drawn fresh, never looked at while the analysis was built).
SCENES_TUNE_SEED = 31


SCENES_TEST_SEED = 37
