"""bcfrepl: a replication suite for the BCFbot paper (Hameed et al. 2025), in simulation and on the rig.

Subpackages (each ``__init__`` says what it imports):

- :mod:`bcfrepl.analysis`: kinematics and energetics from time series (numpy; no simulation);
- :mod:`bcfrepl.fluid`: the reactive fluid forces (a MuJoCo plugin) and what limits the speed;
- :mod:`bcfrepl.logs`: MCAP trial logs: writer, readers, topic schemas (mcap);
- :mod:`bcfrepl.mapping`: the gait map over lags, frequencies and amplitudes;
- :mod:`bcfrepl.native`: C kernels compiled on first use, loaded with ctypes (standard library only);
- :mod:`bcfrepl.rig`: the experiment rig: device interfaces, simulated twin, trials, log analysis;
- :mod:`bcfrepl.rl`: the DRL side (TRPO on TorchRL and its baselines): the only package that imports torch;
- :mod:`bcfrepl.selection`: model selection: which fluid model and parameters reproduce the paper;
- :mod:`bcfrepl.tasks`: the dm_control tasks (thrust, swim, turn);
- :mod:`bcfrepl.video`: overhead pool footage: synthetic clips, tracking, accuracy (OpenCV).

Beside them, the core modules: params (parameter sets), model (the MJCF), cpg, sim (MuJoCo's
batched physics), gaits (open-loop evaluation), paper (its numbers), claims, replication and
report (the paper beside ours), cache, paths, provenance, blocks (generated Markdown blocks),
cli and cli_args, errors, bench, notebooks, render.

torch, torchrl and tensordict are imported only under :mod:`bcfrepl.rl`; no module imports
another in a circle (function-local imports counted: tests/test_architecture.py). The sibling
package ``hardware`` (the rig's robot side and laptop side) is imported by the rig's command line only.
"""
