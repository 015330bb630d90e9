"""A second, independent generator of overhead swimming footage with exact truth (Sec. 5.2, Fig. 6b).

The video analysis was built on clips from :mod:`bcfrepl.video.synth` (MuJoCo, the
rigid-link robot of our parameter set, red and green markers). This module draws other
swimmers directly with OpenCV, so that the analysis can be checked on footage it was not
built from. It shares no code with ``synth``, ``track``, ``background`` or ``analyze``: it imports only
numpy and OpenCV, and its truth comes from its own equations, not from the analysis
functions (a test checks both).

The swimmer. A body of length L (nose to fin tip) parametrised by arclength s in [0, L]
carries a travelling wave of lateral displacement

    y(s, t) = A(s) sin(2 pi (s / lambda - f t) + phi0),   A(s) = A_tail (a0 + (1 - a0) (s / L)^p),

and its along-body coordinate follows from inextensibility, x(s, t) = U t - integral_0^s
sqrt(1 - y_s^2) ds', so s stays the true arclength in every frame. The nose advances at
exactly U along the heading. Kinds:

* ``continuous``: the whole centre line is the curve above;
* ``chain``: a rigid head and rigid links whose joints lie on the curve (straight links
  between them), then the fin.

Both end in a fan-shaped fin (it widens to the trailing edge) whose centre line is the
wave's last part, so the fin bends. The truth, from the equations: tail-beat frequency f,
speed U, fin-track wavelength U / f (the fin tip advances U per period), body wavelength
lambda (the phase of y falls by 2 pi per lambda of arclength), tail-beat amplitude A_tail
(the fin tip's lateral excursion), body length L.

The nuisances, all drawn from one seed: blue water with thin tile grout lines and moving
ripples (refraction warp and caustic brightness), specular glints, uneven light, motion blur
(the fish drawn at several instants across the exposure and averaged), sensor noise, and the
codec (MPEG-4 part 2 through OpenCV's ``VideoWriter``, not the suite's PyAV writer).
Markers (discs on the head centre and the fin tip) in named colours are optional.

Scenes without blue (``Scene.floor``; 'blue_tiles' is the default, and the default scene
draws exactly the frames it always drew):

* ``grey``: grey concrete, blotches at two scales, grain, stains, saw cuts every metre;
* ``white_tiles``: white tiles (10 - 25 cm, each a little brighter or darker), grey grout;
* ``green``: green water with an algae tint (yellow-brown blotches, darker patches), low
  contrast, haze 0.3;
* ``turbid``: brownish silty water, drifting particles, haze 0.5;
* ``backlit``: a near-white diffuser lit from below, debris specks on it and particles
  drifting in the water; the swimmer a dark silhouette (a flow tank filmed from above);
* ``dark``: dark water over a dark floor, where a light body is the bright object.

``FLOOR_BODY_BGR`` gives each floor's swimmer colours by tone (dark, mid-grey, coloured,
light). The haze (``Scene.haze``, default ``FLOOR_HAZE`` of the floor) is the declared share
of the swimmer's contrast the water takes: drawn = water + (1 - haze) (swimmer - water).
Each of the parts below is off by default and comes from its own sub-stream of the seed,
so switching one on changes neither the default draws nor the other parts:

* ``exposure_drift`` a: a global gain 1 + a (0.65 sin + 0.35 sin, slow) and a white balance
  1 +- a / 4 per channel, per frame (``nuisances.exposure_gain_bgr`` in the JSON);
* ``vignette`` v: one corner darkened, by v at the corner;
* ``fin_opacity`` o < 1: a translucent fin (as a back-lit fish's), o of the body's contrast;
* ``shadow_cm`` d: the swimmer's soft shadow on the floor, d away in a drawn direction;
* ``occluder`` 'wall' (a pool wall's coping or a lane rope of floats, static, in a band
  along one side) or 'hand' (an arm and an open hand coming in across one edge and leaving
  again); ``second_swimmer``: a swimmer of 0.45 - 0.7 of the main one's length with its own
  motion, along one side. Each takes a strip beside the main swimmer's framed path, so it
  never touches it; the JSON records the smallest separation over the clip (a lower bound
  of the distance), and the second swimmer's truth apart (``second_swimmer``; ``truth`` is
  always the main swimmer's);
* ``grayscale``: a monochrome stream (OpenCV ``VideoWriter`` with ``isColor=False``: the
  frame converted BGR to grey; decoders return one channel or three equal ones);
* ``station_holding``: the swimmer holds station in a flow of its own speed U, as in a flow
  tank: the water carries the body frame back at U, so the nose stays at its station but
  for a surge of ``surge_cm`` (a sinusoid, period 3 - 6 s); ripples and particles move with
  the flow. The truth (``scene_truth``) then holds the flow speed (the speed through the
  water, U), the nose's mean speed over the ground and the fin track through the water,
  U / f; over the ground there is no fin track.

``SceneSet(seed, n)`` is a declared set of these scenes (``SCENE_RECIPES``: every floor,
every nuisance, grayscale, a light robot-like chain on dark water, a back-lit dark
continuous body, station holding, a close-up, a translucent fin, a shadow), 800x450 and
3 - 3.6 tail beats a clip;
``SCENES_TUNE_SEED`` may be tuned on, ``SCENES_TEST_SEED`` is held out.

The generator lives in :mod:`bcfrepl.video.footage` (``pool_swimmer``: the swimmer;
``pool_scene``: floors and nuisances; ``pool_render``: the drawing; ``pool_sets``: the declared
sets and seeds); this module is its public face.
"""

from __future__ import annotations

from .footage.pool_render import render
from .footage.pool_scene import (
    FLOOR_BODY_BGR,
    FLOOR_HAZE,
    FLOORS,
    OCCLUDERS,
    Scene,
    default_duration_s,
    scene_truth,
)
from .footage.pool_sets import (
    FLOOR_SCENE,
    SCENE_RECIPES,
    SCENES_TEST_SEED,
    SCENES_TUNE_SEED,
    TEST_SEED,
    TUNE_SEED,
    ClipSet,
    SceneSet,
)
from .footage.pool_swimmer import BODY_BGR, MARKER_BGR, Swimmer, random_swimmer

__all__ = [
    "BODY_BGR",
    "FLOOR_BODY_BGR",
    "FLOOR_HAZE",
    "FLOOR_SCENE",
    "FLOORS",
    "MARKER_BGR",
    "OCCLUDERS",
    "SCENE_RECIPES",
    "SCENES_TEST_SEED",
    "SCENES_TUNE_SEED",
    "TEST_SEED",
    "TUNE_SEED",
    "ClipSet",
    "Scene",
    "SceneSet",
    "Swimmer",
    "default_duration_s",
    "random_swimmer",
    "render",
    "scene_truth",
]
