"""The twin fitted to a lab's own trial logs: ``bcfrepl rig fit LOGS... [--family ebt] [--out NAME]``.

The model-selection study (:mod:`bcfrepl.selection`) fits the paper's numbers; this module fits the
same declared free parameters (a family of :data:`bcfrepl.selection.design.FAMILIES`, with its bounds and
reasons) to what a rig recorded: the mount-force profiles of thrust trials at several lags and
frequencies and, where asked, the free-swimming speed and turning rate from motion capture.

The protocol:

1. **Replay, not re-simulate the servos.** Each log's joint angles as the servos reached them
   (``measured_rad``; the goal written where the servos report nothing back), interpolated onto the
   physics step and low-passed with zero phase at :data:`REPLAY_LOWPASS_HZ` (:func:`lowpass_path`:
   the servo loop's samples joined by straight lines have a kink at every sample, on which the
   model's undamped position servos ring), drive the model's joints, from the straight pose at rest
   before the trial's start, on the mount or free (:class:`bcfrepl.sim.BatchSim` with
   ``commands``). What is fitted is then the body and the fluid, not the servo model.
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
   lowers the rms residual by less than :data:`FTOL` of it, or when no damped step lowers it; then,
   one at a time, on from the best end while its search ran out of steps, or from the next-best
   screen point, until two searches stopped by their own rule end within :data:`AGREE_FRACTION` of
   the best end (the best reached twice: a stopping rule that needs no truth) or ``max_starts``
   searches have run; the best end wins. Its Jacobian takes forward differences of :data:`JAC_STEP` of the bounds, then
   Broyden's update after each step (taken afresh when a step fails). Then up to ``hops`` rounds
   from the best end along the Jacobian's sloppiest directions (:func:`bcfrepl.rig.fit_search.hop`:
   moves of :data:`~bcfrepl.rig.fit_search.HOP_STEPS` of the bounds, local searches from the best
   moved points; a round that lowers nothing ends them).
   The best point replayed anywhere (a search's end or a point on its way) is the fit.
   **Why so wide a step, and why the screen:** the replayed force is not periodic under a periodic
   command, and its objective is rough on small scales, which :func:`bcfrepl.rig.fit_study.periodicity`
   measures on a log (the cycles' spread of the mean thrust replayed on the path as logged, low-passed,
   through a damped position loop, and under exact sines at every physics step; and the profile's
   change for 1 g of head mass, which the mount hardly sees). The logged servo path is not periodic
   (the servo loop's jitter, a loaded machine's stalls, the position ticks), and the model's position
   servos (``servo_kv_Nms_per_rad`` 0 in the default set: no damping in the loop) ring at every kink
   of it, with a slow build-up the fin's added mass makes resonant near the tail beat's harmonics.
   The low-pass removes the kinks; a damped loop would remove the ringing too, but it is another
   robot (its profiles miss the measured ones several times more: the study's block), so the replay
   keeps the model's servos, and the roughness that is left is carried into the intervals (step 5)
   as part of the residuals' scale. The fit averages it: the features are means over every analysed
   cycle, every candidate is replayed from the same start (straight, at rest, the same angles), and
   the Jacobian's step is far above the roughness.
5. **Uncertainty.** The reported 95 % interval (``ci95``, :data:`INTERVAL_METHOD`) is calibrated on
   hidden robots (:mod:`bcfrepl.rig.fit_calibration`): the ``parametric`` interval's half-width (below)
   times a factor that the fit study measured by split conformal prediction over its hidden robots
   (drawn from the bounds, recorded on the emulated rig, fitted blind: the scores are their parameters'
   errors in units of that half-width), about the fit, cut at the bounds. **Why:** every interval taken
   from one robot's own logs (those below) misses the part of the model's error that all its logs share
   (the study's block: each covers the truth less often than stated); only robots whose truth is known
   measure it, and split conformal needs nothing of its form, only that the new robot be exchangeable
   with the calibration's (for a physical robot an assumption: the intervals are then at least as wide
   as they must be). The block scores it with each seed's factor on the other seed's sets. Where the
   stored study has no calibration for the family (or ``calibration=None``: the study's own fits), the
   reported interval is :data:`UNCALIBRATED_METHOD`'s, cluster-robust
   with the fitted logs as the clusters, in its delete-one-log jackknife form (CR3 / CV3:
   :func:`cluster_jackknife`, :func:`jackknife_intervals`): the fit refitted without each fitted log in
   turn, on the residuals' linear response at the optimum (:func:`linearise`: the Jacobian there, an
   unweighted bounded least squares as the fit), the variance (G - 1) / G times the sum of the refits'
   squared deviations, the interval the fit's value +- the t quantile with G - 1 degrees of freedom (G
   fitted logs) times its square root. **Why this one (the principle, stated before the study scored
   it):** the model's error is not noise of a known form: it lies partly along the parameters' own
   directions (so the fit absorbs it, and the residuals at the fit, from which any Birge ratio is taken,
   do not show it), and it differs from trial to trial. The one assumption about it that the design
   itself supports is that the trials are recorded apart: errors independent between logs, of any
   shape within one. A cluster-robust interval needs that and nothing more; the jackknife is its form
   with the least downward bias for few clusters, and the t quantile with G - 1 degrees of freedom
   carries its variance's own uncertainty with so few. Its price is width (few logs: few parameters come
   out identifiable), which is the honest price of knowing the model's error only through G trials.
   **What the study found** (docs/logs_and_rig.md, fit-study block, on a fresh seed held out from
   this choice): the premise holds only in part. The fitted logs' pulls on the parameters share a
   part (an error of the replay common to every trial of one robot), which no spread between logs
   can see, so these intervals too cover the truth less often than stated, and no method the fit
   computes from a robot's own logs reaches the stated rate there. The choice is kept as made rather
   than exchanged for the method that covered most on those sets (that would be choosing by the
   result); the block reports every method's rate beside it. The error the trials share is measured
   across robots instead: the calibration above.
   Beside it, for comparison (``ci95_NAME``, :data:`INTERVAL_METHODS`), and not used for the
   identifiable flags: ``parametric``, a parametric bootstrap of the fit linearised at its optimum
   (:func:`parametric_draws`): each of :data:`N_BOOT` replicates adds to the fitted model a residual
   drawn afresh for every fitted log and refits it as the fit does; the 2.5 and
   97.5 % quantiles are the interval. A log's drawn residual is the cycles' noise (normal, the
   standard error of each mean feature from the cycles' scatter) plus the replay's own error: one
   member, with a random sign, of an ensemble that measures it (:func:`replay_error`: the fitted
   set replayed on paths the log allows, its samples joined by straight lines where the world's
   kinks may fall and dithered by the ticks, at points within
   :data:`~bcfrepl.rig.fit_uncertainty.REPLAY_PARAM_JITTER` of the bounds, each minus the replay
   on the low-passed path and its linear response to the step), which keeps the error's shape
   across the features; both times the Birge ratio of the data (:func:`residual_scale`:
   sqrt(chi^2 / (N - p)) of the residuals at the fit over the modelled SD, when above 1). It holds
   only as far as that model of the error is the world's. ``combined``: the parametric intervals
   widened about the fit by the square root of the jackknife's between-log variance measured in the
   bootstrap's covariance (:func:`jackknife_inflation`, :func:`inflated_intervals`), when above 1:
   the two do not estimate different things (the jackknife's spread contains the noise the bootstrap
   draws), so their variances are not added; the bootstrap gives the shape, the jackknife pooled over
   the parameters the scale. ``profile``: the profile likelihood of the linearised model, weighted by
   the Birge-scaled SD, cut at the chi^2 quantile (:func:`profile_intervals`). ``independent``:
   normal draws of the same SD per feature. ``two_level_bootstrap``: the earlier two-level
   bootstrap (:func:`bootstrap`: logs and cycles with replacement plus a model error from the
   held-out thrust logs). The study's block compares their coverage. A parameter whose
   effect on the fitted logs is nil, or whose interval spans :data:`IDENTIFIABLE_FRACTION` of its
   bounds or more, is reported unidentifiable from these logs; one without effect goes back to the
   start's value, the others keep the fit's (put back at the start, the rest would move to
   compensate). The **noise floor** (:func:`noise_floor`): per thrust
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
from . import fit_calibration
from .fit_replay import (
    AGREE_FRACTION,
    CI_LEVEL,
    FTOL,
    IDENTIFIABLE_FRACTION,
    JAC_STEP,
    N_BOOT,
    N_FEATURES,
    N_HARMONICS,
    PHYSICS_DT_S,
    PRE_ROLL_S,
    REPLAY_LOWPASS_HZ,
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
    lowpass_path,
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
    cluster_jackknife,
    design_table,
    discrepancy,
    inflated_intervals,
    interval_methods,
    jackknife_inflation,
    jackknife_intervals,
    noise_floor,
    parametric_draws,
    profile_intervals,
    replay_error,
    residual_scale,
)

#: every name of the fit's modules, importable from here
__all__ = [
    "AGREE_FRACTION",
    "CI_LEVEL",
    "INTERVAL_METHOD",
    "INTERVAL_METHODS",
    "UNCALIBRATED_METHOD",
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
    "REPLAY_LOWPASS_HZ",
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
    "cluster_jackknife",
    "discrepancy",
    "fit",
    "format_report",
    "global_search",
    "held_out_score",
    "linearise",
    "load_trial",
    "local_search",
    "log_rows",
    "lowpass_path",
    "noise_floor",
    "inflated_intervals",
    "interval_methods",
    "jackknife_inflation",
    "jackknife_intervals",
    "parametric_draws",
    "profile_intervals",
    "preset_path",
    "replay_error",
    "residual_scale",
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


#: the intervals the fit computes, by the name of their report field (``ci95_NAME``); ``ci95`` is
#: :data:`INTERVAL_METHOD`'s (the module doc, step 5: why)
INTERVAL_METHODS = ("jackknife", "parametric", "combined", "profile", "independent", "two_level_bootstrap")
#: the interval the fit reports (``ci95``) and calls parameters identifiable by: calibrated on the fit
#: study's hidden robots (:mod:`bcfrepl.rig.fit_calibration`) where the study has the family ...
INTERVAL_METHOD = "calibrated"
#: ... else this one (the module doc, step 5)
UNCALIBRATED_METHOD = "jackknife"


def fit(
    paths,
    config: FitConfig = FitConfig(),  # noqa: B008
    progress=None,
    keep_state: dict | None = None,
    calibration: dict | str | None = "auto",
) -> dict:
    """Fit ``config.family``'s free parameters to the logs; returns the report (see the module doc).
    ``keep_state``, a dict, receives what the intervals are computed from (the linear response at the fit
    over every log, the split, the replay-error ensemble, the residuals' scale), so that they can be
    recomputed without refitting (:func:`bcfrepl.rig.fit_study.interval_state`). ``calibration``: the
    conformal factor of :func:`bcfrepl.rig.fit_calibration.calibration` (``'auto'``: the stored study's,
    where it has the family; None: none, the fit study's own fits, from which the factor is taken)."""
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
    rerr = replay_error(fam, z1, fit_t, rng, lin)
    scale = residual_scale(lin, fit_t, int(chosen.sum()), rerr["sd_N"])
    # the intervals (module doc, step 5): the parametric bootstrap with the replay's error drawn from its
    # ensemble (structured), independent normal draws of the same SD, the delete-one-log jackknife
    # (cluster-robust: the one reported), the bootstrap widened by the jackknife's between-log scale, the
    # profile likelihood of the linearised model, and the earlier two-level bootstrap
    ivs, jk, kappa = interval_methods(lin, ci, scale, rerr.get("deviations_N", {}), disc["N"], rng, N_BOOT)
    cal = fit_calibration.load(config.family) if calibration == "auto" else calibration
    if cal:  # the parametric interval's half-width times the factor, about the fit, cut at the bounds
        ivs["calibrated"] = np.array(
            [
                fit_calibration.calibrated_interval(z1[k], ivs[cal["base"]][j], cal["factor"], 0.0, 1.0)
                for j, k in enumerate(ci)
            ]
        )
    method = INTERVAL_METHOD if cal else UNCALIBRATED_METHOD
    iv1 = ivs[method].copy()
    sens = np.sqrt(np.sum(lin.J**2, axis=0))
    nil = sens < 1e-6 * max(sens.max(), 1e-12)
    ident = (~nil) & (iv1[:, 1] - iv1[:, 0] < IDENTIFIABLE_FRACTION)
    # a parameter without effect goes back to the start (the screen moved it at random); the others
    # keep the fit's values, the unidentifiable ones flagged (put back at the start, the rest would
    # move to compensate)
    z = z1.copy()
    z[ci[nil]] = x_start[ci[nil]]
    iv1[nil] = [0.0, 1.0]  # without effect: the bounds
    iv = {k: iv1[j] for j, k in enumerate(ci)}
    floors = noise_floor(obj.cycles(z), fit_t)
    rep = _report(fam, config, trials, fit_i, held_i, names, chosen, x_start, z1, z, iv, ident, nil, sens, ci)
    rep.update(_predictions(fam, trials, held_i, fit_i, every, z, obj))
    rep["search"] = {"stage1": {k: v for k, v in g.items() if k != "z"}}
    rep["noise_floor"] = floors
    rep["discrepancy"] = disc
    rep["residual_scale"] = scale
    rep["interval_method"] = method
    rep["calibration"] = cal
    rep["jackknife"] = {"logs": jk["G"], "inflation_over_parametric": kappa}
    rep["replay_error"] = {
        "members": rerr.get("members"),
        "sd_rms_N": _rms(np.concatenate(list(rerr["sd_N"].values()))) if rerr["sd_N"] else 0.0,
        "mean_rms_N": _rms(np.concatenate(list(rerr["mean_N"].values()))) if rerr["mean_N"] else 0.0,
    }
    lo, width = fam.lower, fam.upper - fam.lower
    for j, k in enumerate(ci):
        row = rep["parameters"][k]
        for m, v in ivs.items():
            row[f"ci95_{m}"] = (
                [float(lo[k]), float(lo[k] + width[k])] if nil[j] else [float(lo[k] + x * width[k]) for x in v[j]]
            )
    rep["design"] = design_table(lin_all, trials, noise_floor(lin_all.C0, trials), names)
    rep["rms_fit"] = obj.rms(z)
    rep["evaluations"] = obj.nfev + every.nfev
    rep["wall_s"] = time.time() - t_wall
    if keep_state is not None:
        keep_state.update(
            {
                "z_fit": z1,
                "free": lin_all.free,
                "cols": ci,
                "nil": nil,
                "fit_i": np.asarray(fit_i, int),
                "held_i": np.asarray(held_i, int),
                "kinds": np.array([t.kind for t in trials]),
                "files": np.array([t.path.name for t in trials]),
                "names": np.array(names),
                "lower": fam.lower,
                "upper": fam.upper,
                "birge_ratio": scale["birge_ratio"],
                "discrepancy_N": disc["N"],
                "seed": config.seed,
                **{f"C0_{i}": c for i, c in enumerate(lin_all.C0)},
                **{f"Jc_{i}": c for i, c in enumerate(lin_all.Jc)},
                **{f"sd_{i}": np.asarray(v) for i, v in enumerate(scale["sd_N"])},
                **{f"floor_sd_{i}": np.asarray(v) for i, v in enumerate(scale["floor_sd_N"])},
                **{f"replay_dev_{i}": v for i, v in rerr.get("deviations_N", {}).items()},
            }
        )
    return rep
