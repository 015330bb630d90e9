"""Reactive (added-mass) fluid forces beside MuJoCo's quasi-steady model, and the robot's surface, foil and
servo terms (paper Sec. 4.1, 4.2, 5.1, 6.1, 6.3).

``fluid_model='ebt'`` in a parameter set makes :func:`bcfrepl.model.make_mjcf` call
:func:`patch_mjcf`, which adds the MuJoCo passive-force plugin ``bcfrepl.ebt`` (Lighthill's
elongated-body theory; :mod:`bcfrepl.fluid.ebt`). :mod:`bcfrepl.fluid.diagnostics` measures,
from any midline time series, what limits the speed: head recoil, the fin edge's lateral
velocity and slope, slip, Lighthill's mean thrust, the zero-thrust speed and the
thrust-drag balance. :mod:`bcfrepl.fluid.study` runs the factor study of notebook 07.

Imports numpy, pandas and mujoco (inside functions: building and registering the plugin, the
diagnostics' and the benchmark's own runs; scipy and tqdm too). Of bcfrepl, ebt imports only
params and native (the plugin's compiler); diagnostics params, analysis and model; the study
gaits, paper, paths and params, and inside its functions model, sim, analysis, replication and
selection; the benchmark cpg, model and params. Never torch, directly or not.
"""

from .ebt import config_for, load_plugin, patch_mjcf, plugin_library  # noqa: F401
