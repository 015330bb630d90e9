"""Reactive (added-mass) fluid forces beside MuJoCo's quasi-steady model, and the robot's surface, foil and
servo terms (paper Sec. 4.1, 4.2, 5.1, 6.1, 6.3).

``fluid_model='ebt'`` in a parameter set makes :func:`bcfrepl.model.make_mjcf` call
:func:`patch_mjcf`, which adds the MuJoCo passive-force plugin ``bcfrepl.ebt`` (Lighthill's
elongated-body theory; :mod:`bcfrepl.fluid.ebt`). The studies that use it
(the speed diagnostics, the factor study, the plugin's benchmark) are :mod:`bcfrepl.speed_limits`.

Imports numpy, pandas and mujoco (inside functions: building and registering the plugin, the
diagnostics' and the benchmark's own runs; scipy and tqdm too). Of bcfrepl, ebt imports only
params and native (the plugin's compiler). Never torch, directly or not.
"""

from .ebt import config_for, load_plugin, patch_mjcf, plugin_library  # noqa: F401
