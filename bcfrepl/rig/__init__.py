"""The experiment rig (paper Sec. 4 - 6): device interfaces, the simulated twin, trials, analysis.

- :mod:`~bcfrepl.rig.devices`: the device interfaces (servo bus, load cell, motion capture,
  power, clock) both backends implement;
- :mod:`~bcfrepl.rig.sim_twin`: the MuJoCo twin behind them (through bcfrepl.sim);
- :mod:`~bcfrepl.rig.trials`, :mod:`~bcfrepl.rig.experiments`, :mod:`~bcfrepl.rig.named_gaits`:
  the trials, the paper's batches of them, the named gaits;
- :mod:`~bcfrepl.rig.analyze`, :mod:`~bcfrepl.rig.fit`: trial logs -> the paper's numbers, and
  the twin fitted to them; :mod:`~bcfrepl.rig.cli`: ``bcfrepl rig``.

Imports numpy (scipy, pandas and tqdm inside functions) and of bcfrepl: analysis, cpg, gaits,
logs, model, params, paper, paths, provenance, sim, errors, cli_args and (inside functions) the
model selection; mujoco only through sim and model, never torch.
The physical backend registers itself in :mod:`~bcfrepl.rig.registry` (``hardware.laptop``
does, when imported); the command line imports it, nothing else here names the hardware package.
"""
