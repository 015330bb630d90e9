"""Model selection: which fluid model and robot parameters reproduce the paper (Sec. 3.4, 4.1, 5.1, 6, Table 1).

The paper gives no fluid model, fin size, head mass or coefficients. This package asks, for
each model family (:data:`FAMILIES`: MuJoCo's inertia-box model, its quasi-steady
ellipsoid model, the ellipsoid model plus elongated-body reactive forces, and the last two with
the robot's physics freed beside them: the servo's torque-speed line and update rate, the
surface's depth and wave drag, the fin's foil lift), whether
*some* parameter set inside declared, physically argued bounds reproduces the paper, and
which family does best on claims that no fit ever saw.

The protocol is data (:func:`protocol`, in :mod:`.design`; its hash is stored with every study and a test compares
them). It was first declared after the replication table had shown every claim's verdict for three
models, before the study's first run; every later change, each made after a result had been
seen, is listed with that result in :data:`PROTOCOL_CHANGES` (docs/model_selection.md shows the
list). In words:

1. **Free parameters** per family (:class:`Family`), each with bounds and the reason for
   them (hardware or literature; never chosen to make a number look right). Everything else
   stays as in ``uncalibrated`` (with Magnus lift 0, :mod:`bcfrepl.selection.fluid_fit`).
2. **Two fit sets** (:data:`FIT_SETS`): ``forces`` = F_a at the paper's three posture lags
   (:data:`bcfrepl.paper.FORCE_TARGETS_N` at the lags of the paper's posture words, 1 Hz, U = 0.3
   rad); ``forces+speed`` = those and the sub-carangiform's free speed at its posture lag, 1 Hz:
   the paper's simulated fin-track wavelength at 1 Hz read as distance per tail beat (FACTS.md).
   A third fit set, **the paper's simulation** (:data:`PAPER_SIM`, :func:`run_paper_sim`): the
   three forces and all three simulated fin tracks, a front per family and a verdict whether
   Sec. 5.1 can hold within the bounds; its optimum is scored on the robot's claims only and is
   never a candidate for the default.
3. **A global search** per family: NSGA-II (``pymoo``) on two objectives, the rms relative
   force residual and the relative speed residual, from several seeds (multi-start); every
   evaluated point is kept (the archive). Its non-dominated points are the **Pareto front**:
   whether the paper's forces and its speed can both hold in a family is read off the front,
   not asserted. The fit-set optima are archive points: ``forces`` minimises the force
   residual, ``forces+speed`` the rms over all four residuals.
4. **Held-out claims**, split once by id in the claim registry (:data:`bcfrepl.claims.CLAIMS`)
   into a **validation set** (chooses the default: speeds and their growth, fin-track
   wavelengths, their ratios, the CoT cells that divide by those speeds) and a **test set**
   (never used for a choice: turning, CoTu, backward speed, mean thrust). A number the paper
   measured twice (its simulation and its robot) that we can only simulate is one claim, the
   second paper number shown beside it. Claims whose observables are tied by a declared
   relation form one independent quantity (:func:`bcfrepl.claims.quantities`); a fit uses up
   what it determines (:func:`bcfrepl.claims.used_up`); the scores count quantities, claims beside.
5. **Physical checks** of the gaits a policy trains to (the lags where F_a = F_d): every gait
   swims forward; speed order anguilliform < sub-carangiform < carangiform; speed continuous in
   the lag (no jump between neighbouring lags of a gait map; bistable lags shown with the
   initial conditions that select them); Strouhal number St = f A_pp / U in 0.2 - 0.4 (cruising
   swimmers, Taylor, Nudds and Thomas 2003).
6. **The rule** (:func:`choose_default`): among the candidates passing every physical check, the
   largest fraction of validation quantities reproduced (within 20 %), then of validation claims,
   then the lower median relative error; if none passes, the one passing most checks first, and
   the README says that none passes.
7. **The power model**: the servos' idle (no-load running) current is fitted to one Table 1
   cell (the sub-carangiform's CoT at 1.0 Hz) inside the range of hobby-servo datasheets; every
   other CoT cell and all of CoTu stay held out (:func:`fit_power`).

``python -m bcfrepl.selection`` (``make calibrate``) runs the study and writes
``data/params/selected/*.json`` (one parameter set per family and fit set), the archive and
``data/params/model_selection.json`` (fronts, scores, checks, the chosen default), then fills
docs/model_selection.md from it; ``python -m bcfrepl.selection fluid-fit`` runs the
two-coefficient quasi-steady fit (``data/params/calibrated.json``).

The modules, top to bottom of the study:

- :mod:`.fluid_fit`: free-parameter keys and their application, the two-coefficient fit;
- :mod:`.design`: the protocol as data (families, fit sets, objectives, check settings,
  :func:`protocol`, :data:`PROTOCOL_CHANGES`);
- :mod:`.search`: the fit objectives, NSGA-II and CMA-ES, reading an archive;
- :mod:`.power`: the power model; :mod:`.checks`: the physical checks;
- :mod:`.study`: one candidate's assessment, the whole study, the stored files;
- :mod:`.docs`: the tables and docs/model_selection.md's blocks; :mod:`.cli`: the command line.

**Imports.** The package builds on :mod:`bcfrepl.replication` (the held-out study and its claim
rows) and on :mod:`bcfrepl.claims` (the claims' split, what each fit set uses up, the rule), which
the replication table reads too; neither imports anything from here. Beyond them it uses
:mod:`bcfrepl.paper`, :mod:`bcfrepl.params`, :mod:`bcfrepl.gaits`, :mod:`bcfrepl.sim`,
:mod:`bcfrepl.analysis`, :mod:`bcfrepl.blocks` and :mod:`bcfrepl.paths`.
"""

# The package exports its run and its rule only, and loads neither until asked (importing
# bcfrepl.selection.design does not load the study): every other name is imported from the
# submodule that defines it (tests/test_architecture.py).
__all__ = ["choose_default", "run"]


def __getattr__(name: str):
    if name == "run":
        from .study import run

        return run
    if name == "choose_default":
        from ..claims import choose_default

        return choose_default
    raise AttributeError(f"module {__name__!r} has no attribute {name!r} (import it from its submodule)")
