"""The twin fitted to a lab's own trial logs: ``bcfrepl rig fit LOGS... [--family ebt] [--out NAME]``.

The model-selection study (:mod:`bcfrepl.selection`) fits the paper's numbers; this module fits the
same declared free parameters (a family of :data:`bcfrepl.selection.design.FAMILIES`, with its bounds and
reasons) to what a rig recorded: the mount-force profiles of thrust trials at several lags and
frequencies and, where asked, the free-swimming speed and turning rate from motion capture.

The protocol:

1. **Replay, not re-simulate the servos.** Each log's joint angles as the servos reached them
   (``measured_rad``; the goal written where the servos report nothing back) drive the model's
   joints, from the straight pose at rest before the trial's start, on the mount or free
   (:class:`bcfrepl.sim.BatchSim` with ``commands``). What is fitted is then the body and the
   fluid, not the servo model.
2. **What is compared.** Thrust logs: the force over a tail-beat cycle, Fx and Fy, as their means
   and the amplitudes of their first :data:`N_HARMONICS` harmonics of the tail beat (N;
   :func:`_cycle_profiles`), averaged over the analysed cycles (the window of
   :func:`bcfrepl.rig.analyze.summarize`: all whole cycles but the first two). Free logs
   (only when fitted): the forward speed and the yaw rate over the same window, scaled by
   :data:`SPEED_SCALE_CM_S` and :data:`YAW_SCALE_DEG_S`; these are not smooth in the parameters
   (a free swimmer's yaw wanders), and a finite-difference fit that includes them may not move.
3. **The split.** ``held_out='auto'``: when there are thrust logs, every free-swimming log is
   held out (the fit sees thrust alone) and, with four or more thrust logs, every fourth one
   as well; else every third log. ``'every:K'``: every K-th log of each kind (sorted by name).
   The held-out logs are only predicted and scored.
4. **The fit** (:func:`global_search`), in coordinates scaled to the bounds: the start (the default
   set's values where it is of the family) and ``screen`` scrambled Sobol points over the bounds
   are scored, then a Levenberg-Marquardt search (bounded steps, :func:`local_search`) runs from the
   ``starts`` best of them, each stopping after ``max_iter`` trial steps, when an accepted step
   lowers the rms residual by less than :data:`FTOL` of it, or when no damped step lowers it; the
   best end wins. Its Jacobian takes forward differences of :data:`JAC_STEP` of the bounds, then
   Broyden's update after each step (taken afresh when a step fails).
   **Why so wide a step, and why the screen:** the replayed force is not periodic under a periodic
   command, for two reasons that :func:`bcfrepl.rig.fit_study.periodicity` measures on a log (the
   cycles' spread of the mean thrust replayed as logged, with a damped position loop, and under
   exact sines at every physics step). The logged servo path itself is not periodic: the servo
   loop's samples carry its jitter and a loaded machine's stalls, interpolated linearly between
   samples; exact sines are periodic to a small fraction of it. And the model's position servos
   (``servo_kv_Nms_per_rad`` 0 in the default set: no damping in the position loop) ring at the
   joint's natural frequency (the servo stiffness over the armature) at every kink of that path,
   which a damped loop mostly but not always reduces. With tiny finite-difference steps the
   objective then looks rough and a local fit stops on noise. The fit averages it: the features
   are means over every analysed cycle, every candidate is replayed from the same start
   (straight, at rest, the same angles), and the Jacobian's step is far above the roughness. What
   does not average out: the emulated world rings on its own samples of the servos' path and the
   replay on the logged ones, so even the truth's replay misses each log by more than the cycles'
   scatter (the model's error, step 5).
5. **Uncertainty.** The residuals' linear response around the fit (:func:`linearise`: per log and
   per cycle, the residual and its derivative by each parameter) is refitted on :data:`N_BOOT`
   bootstrap replicates drawn on two levels (:func:`bootstrap`: the logs with replacement, then each
   drawn log's cycles with replacement, the measured and the simulated cycle paired) and carrying an
   error of the model per thrust log (normal, its SD what the held-out thrust logs' residuals at the
   fit show beyond their noise floor: :func:`discrepancy`; the replay's error does not average out
   over cycles, see step 4), a bounded least squares each; the 2.5 and 97.5 % quantiles are the 95 %
   interval. A parameter whose effect on the fitted logs is nil, or whose interval spans
   :data:`IDENTIFIABLE_FRACTION` of its bounds or more, is reported unidentifiable from these logs;
   one without effect goes back to the start's value, the others keep the fit's (put back at the
   start, the rest would move to compensate). The **noise floor** (:func:`noise_floor`): per thrust
   log, the standard error of its mean residual features from the cycles' scatter. **Worth
   fitting:** every log is also predicted by the unfitted default set, and the report says whether
   the fit beats it on every held-out log (``verdict``). **The design table**
   (:func:`design_table`): per log and parameter, the rms change of the log's residuals for 10 % of
   the parameter's bounds over the log's noise: which trials identify which parameter, free swims
   included (held out or not).
6. **The preset.** The fitted set is written as a parameter file (``data/params/fitted/NAME.json``,
   which ``--params NAME`` loads; or a path) with the fit's report as its provenance.

The steps live in :mod:`~bcfrepl.rig.fit_replay` (1 - 3: the logs, the replay, the split, the
objective), :mod:`~bcfrepl.rig.fit_search` (4), :mod:`~bcfrepl.rig.fit_uncertainty` (5) and
:mod:`~bcfrepl.rig.fit_report` (the report, the predictions, 6); :func:`fit` runs them, and every
name of theirs is importable from here.
"""

from __future__ import annotations

import time

import numpy as np

from ..params import FITTED_DIR
from .fit_replay import (
    CI_LEVEL,
    FTOL,
    IDENTIFIABLE_FRACTION,
    JAC_STEP,
    N_BOOT,
    N_FEATURES,
    N_HARMONICS,
    PHYSICS_DT_S,
    PRE_ROLL_S,
    SPEED_SCALE_CM_S,
    YAW_SCALE_DEG_S,
    FitConfig,
    Objective,
    TrialData,
    _cycle_profiles,
    _rms,
    _start_point,
    _window,
    check_rule,
    load_trial,
    residuals,
    simulate,
    split,
)
from .fit_report import (
    _jsonable,
    _predictions,
    _report,
    format_report,
    held_out_score,
    log_rows,
    preset_path,
    write_preset,
)
from .fit_search import (
    Linear,
    _bounded_step,
    global_search,
    linearise,
    local_search,
)
from .fit_uncertainty import (
    _intervals,
    bootstrap,
    design_table,
    discrepancy,
    noise_floor,
)

#: every name of the fit's modules, importable from here
__all__ = [
    "CI_LEVEL",
    "FITTED_DIR",
    "FTOL",
    "FitConfig",
    "IDENTIFIABLE_FRACTION",
    "JAC_STEP",
    "Linear",
    "N_BOOT",
    "N_FEATURES",
    "N_HARMONICS",
    "Objective",
    "PHYSICS_DT_S",
    "PRE_ROLL_S",
    "SPEED_SCALE_CM_S",
    "TrialData",
    "YAW_SCALE_DEG_S",
    "_bounded_step",
    "_cycle_profiles",
    "_intervals",
    "_jsonable",
    "_predictions",
    "_report",
    "_rms",
    "_start_point",
    "_window",
    "bootstrap",
    "check_rule",
    "design_table",
    "discrepancy",
    "fit",
    "format_report",
    "global_search",
    "held_out_score",
    "linearise",
    "load_trial",
    "local_search",
    "log_rows",
    "noise_floor",
    "preset_path",
    "residuals",
    "simulate",
    "split",
    "write_preset",
]


def _prepare(paths, config: FitConfig):
    from bcfrepl.selection.design import FAMILIES

    if config.family not in FAMILIES:
        raise ValueError(f"--family: one of {', '.join(FAMILIES)}, got {config.family!r}")
    fam = FAMILIES[config.family]
    trials = [p if isinstance(p, TrialData) else load_trial(p) for p in paths]
    fit_i, held_i = split(trials, config.held_out)
    names = [f.key for f in fam.free]
    chosen = np.array([not config.only or k in config.only for k in names])
    if config.only and not chosen.any():
        raise ValueError(f"--only: none of {list(config.only)} is a free parameter of {fam.name} ({names})")
    return fam, trials, fit_i, held_i, names, chosen


def fit(paths, config: FitConfig = FitConfig(), progress=None) -> dict:  # noqa: B008
    """Fit ``config.family``'s free parameters to the logs; returns the report (see the module doc)."""
    t_wall = time.time()
    fam, trials, fit_i, held_i, names, chosen = _prepare(paths, config)
    fit_t = [trials[i] for i in fit_i]
    obj = Objective(fam, fit_t, progress)
    every = Objective(fam, trials)  # every log, for the design table and the predictions
    x_start = _start_point(fam)
    # stage 1: every chosen parameter, globally
    g = global_search(obj, x_start, chosen, config)
    z1 = g["z"]
    lin_all = linearise(every, z1, np.nonzero(chosen)[0])
    lin = lin_all.subset(fit_i)
    rng = np.random.default_rng(config.seed)
    ci = np.nonzero(chosen)[0]
    disc = discrepancy(lin_all, trials, fit_i, held_i, int(chosen.sum()))
    draws1 = bootstrap(lin, ci, N_BOOT, rng, discrepancy_N=disc["N"])
    iv1 = _intervals(draws1)
    sens = np.sqrt(np.sum(lin.J**2, axis=0))
    nil = sens < 1e-6 * max(sens.max(), 1e-12)
    ident = (~nil) & (iv1[:, 1] - iv1[:, 0] < IDENTIFIABLE_FRACTION)
    # a parameter without effect goes back to the start (the screen moved it at random); the others
    # keep the fit's values, the unidentifiable ones flagged (put back at the start, the rest would
    # move to compensate)
    z = z1.copy()
    z[ci[nil]] = x_start[ci[nil]]
    iv = {k: iv1[j] for j, k in enumerate(ci)}
    floors = noise_floor(obj.cycles(z), fit_t)
    rep = _report(fam, config, trials, fit_i, held_i, names, chosen, x_start, z1, z, iv, ident, nil, sens, ci)
    rep.update(_predictions(fam, trials, held_i, fit_i, every, z, obj))
    rep["search"] = {"stage1": {k: v for k, v in g.items() if k != "z"}}
    rep["noise_floor"] = floors
    rep["discrepancy"] = disc
    rep["design"] = design_table(lin_all, trials, noise_floor(lin_all.C0, trials), names)
    rep["rms_fit"] = obj.rms(z)
    rep["evaluations"] = obj.nfev + every.nfev
    rep["wall_s"] = time.time() - t_wall
    return rep
