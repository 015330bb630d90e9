"""Trust Region Policy Optimization in TorchRL's idiom (paper Sec. 3.1, Algorithm I, eq. 3 - 8).

TorchRL ships no TRPO; this module builds one from its primitives: a
``ProbabilisticActor`` (MLP 2 x 64, Gaussian with a state-independent log-std), a
``ValueOperator``, TorchRL's ``GAE``, and a ``LossModule`` (:class:`TRPOLoss`:
TensorDict in, TensorDict of named losses out). :class:`TRPO` performs one update on a
collected batch (TensorDict in, TensorDict of statistics out):

1. advantages by GAE (gamma, lambda) from the value network (eq. 5 - 6);
2. the surrogate L(theta) = E[pi_theta(a|s) / pi_old(a|s) A] (eq. 7) and its gradient g;
3. the natural direction x = H^-1 g by conjugate gradient, H the Hessian of the mean
   KL(pi_old || pi_theta) at theta_old applied through Fisher-vector products (double
   backward, automatic differentiation) with damping: Hv + damping v;
4. the maximal step sqrt(2 delta / x^T H x) x (eq. 8: KL <= delta, second-order);
5. a backtracking line search that accepts the first step whose *exact* mean KL is
   <= delta and whose surrogate improves; if none, the old parameters are kept. A trial
   rejected for its KL shrinks to the fraction the quadratic model puts just inside delta
   (``kl_rescale_margin``), one rejected for its surrogate by ``backtrack_coeff``;
6. value regression on the GAE returns (Adam, minibatches).

Every hyperparameter is a field of :class:`TRPOConfig` with its meaning and value.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import TensorDictModule
from torch import nn
from torch.distributions import Independent, Normal, kl_divergence
from torchrl.modules import MLP, IndependentNormal, ProbabilisticActor, ValueOperator
from torchrl.objectives import LossModule
from torchrl.objectives.value import GAE


@dataclass(frozen=True)
class TRPOConfig:
    """TRPO hyperparameters (paper symbol and value where the paper gives one)."""

    max_kl: float = 0.001  #: delta, the trust region on the mean KL per update (paper Table 2: 0.001)
    gamma: float = 0.99  #: discount gamma (paper Table 2: 0.99)
    gae_lambda: float = 0.95  #: GAE lambda (not in the paper; the usual value)
    hidden: tuple = (64, 64)  #: policy and value MLP hidden sizes (paper: 2 hidden layers x 64)
    activation: str = "tanh"  #: hidden activation (not in the paper)
    #: initial log of the policy std: std 0.5 rad. With std 1 the lower tail is clipped at psi = 0
    #: (the largest force), which biases the mean past the answer and costs iterations of
    #: overshoot; std 0.5 keeps the tail inside the lag range (``make bench``'s "rl quick
    #: training" line gives the iterations it takes).
    init_log_std: float = -0.6931471805599453
    init_last_layer_scale: float = 0.01  #: last policy layer scaled so the mean action starts near 0
    #: weight initialisation: "orthogonal" (hidden layers gain sqrt(2), the policy's last layer
    #: gain ``init_last_layer_scale``, the value's 1, biases 0: the usual scheme for TRPO / PPO,
    #: sb3's) or "pytorch" (PyTorch's default, the policy's last layer x ``init_last_layer_scale``).
    #: The natural-gradient step is nearly invariant to the parametrisation, so the choice
    #: hardly matters here; "orthogonal" aligns the networks with sb3-contrib's for the
    #: comparison.
    init: str = "orthogonal"
    cg_iters: int = 10  #: conjugate-gradient iterations for H^-1 g
    cg_damping: float = 0.1  #: damping added to the Fisher-vector product (H + damping I)
    cg_residual_tol: float = 1e-10  #: CG stops when the squared residual falls below this
    backtrack_coeff: float = 0.8  #: line-search shrink factor per trial
    max_backtracks: int = 10  #: line-search trials before the old parameters are kept
    #: when a trial's exact KL exceeds delta, shrink the step to the fraction the quadratic
    #: model predicts lands at ``kl_rescale_margin x delta`` (KL ~ step^2: frac x
    #: sqrt(margin delta / KL)) instead of by ``backtrack_coeff`` (kept for a surrogate that
    #: does not improve, and as the largest shrink). The second-order full step overshoots
    #: the exact KL(old || new) by a few % whenever the std shrinks, as it does on the thrust
    #: task; a fixed 0.8 then spends only 0.8^2 = 64 % of the KL budget on that update.
    #: 0 disables (plain backtracking, as sb3-contrib and the original TRPO).
    kl_rescale_margin: float = 0.98
    normalize_advantage: bool = True  #: advantages standardised per batch
    vf_lr: float = 3e-3  #: value network Adam learning rate
    vf_epochs: int = 5  #: passes over the batch per update for the value regression
    vf_minibatches: int = 4  #: minibatches per value epoch

    def to_dict(self) -> dict:
        return asdict(self)


_ACT = {"tanh": nn.Tanh, "relu": nn.ReLU}


def _init_mlp(mlp: nn.Module, config: TRPOConfig, last_gain: float) -> None:
    """Initialise an MLP's linear layers as ``config.init`` says (see :class:`TRPOConfig`)."""
    lins = [m for m in mlp.modules() if isinstance(m, nn.Linear)]
    if config.init not in ("orthogonal", "pytorch"):
        raise ValueError(f"init must be 'orthogonal' or 'pytorch', got {config.init!r}")
    with torch.no_grad():
        for i, lin in enumerate(lins):
            last = i == len(lins) - 1
            if config.init == "orthogonal":
                nn.init.orthogonal_(lin.weight, gain=last_gain if last else 2**0.5)
                lin.bias.zero_()
            elif last:
                lin.weight.mul_(last_gain)
                lin.bias.zero_()


class ObsScaling(nn.Module):
    """A fixed affine map of the observation, (obs - loc) / scale, in front of an MLP (no
    parameters, nothing saved: rebuilt from the run's config). Identity by default."""

    def __init__(self, obs_dim: int, loc=None, scale=None):
        super().__init__()
        loc = torch.zeros(obs_dim) if loc is None else torch.as_tensor(loc, dtype=torch.float32).reshape(obs_dim)
        scale = torch.ones(obs_dim) if scale is None else torch.as_tensor(scale, dtype=torch.float32).reshape(obs_dim)
        if not bool((scale > 0).all()):
            raise ValueError("observation scale must be positive")
        self.identity = bool((loc == 0).all() and (scale == 1).all())
        self.register_buffer("loc", loc, persistent=False)
        self.register_buffer("scale", scale, persistent=False)

    def forward(self, obs):
        return obs if self.identity else (obs - self.loc) / self.scale


class GaussianPolicyNet(nn.Module):
    """obs -> (loc, scale): MLP mean and a learned state-independent log-std."""

    def __init__(self, obs_dim: int, act_dim: int, config: TRPOConfig, obs_loc=None, obs_scale=None):
        super().__init__()
        self.mlp = MLP(
            in_features=obs_dim,
            out_features=act_dim,
            num_cells=list(config.hidden),
            activation_class=_ACT[config.activation],
        )
        _init_mlp(self.mlp, config, config.init_last_layer_scale)
        self.log_std = nn.Parameter(torch.full((act_dim,), float(config.init_log_std)))
        self.obs_scaling = ObsScaling(obs_dim, obs_loc, obs_scale)

    def forward(self, obs):
        loc = self.mlp(self.obs_scaling(obs))
        return loc, self.log_std.exp().expand_as(loc)


def make_actor(
    obs_dim: int, act_dim: int, config: TRPOConfig, spec=None, obs_loc=None, obs_scale=None
) -> ProbabilisticActor:
    """The stochastic policy pi_theta(a|s) as a TorchRL ProbabilisticActor (``obs_loc`` /
    ``obs_scale``: a fixed input scaling, :class:`ObsScaling`)."""
    net = TensorDictModule(
        GaussianPolicyNet(obs_dim, act_dim, config, obs_loc, obs_scale),
        in_keys=["observation"],
        out_keys=["loc", "scale"],
    )
    return ProbabilisticActor(
        net,
        in_keys=["loc", "scale"],
        distribution_class=IndependentNormal,
        spec=spec,
        safe=False,
        return_log_prob=False,
    )


def make_value(obs_dim: int, config: TRPOConfig, obs_loc=None, obs_scale=None) -> ValueOperator:
    """The state-value function V_phi(s) (the same input scaling as the policy)."""
    mlp = MLP(
        in_features=obs_dim, out_features=1, num_cells=list(config.hidden), activation_class=_ACT[config.activation]
    )
    if config.init == "orthogonal":
        _init_mlp(mlp, config, 1.0)
    scaling = ObsScaling(obs_dim, obs_loc, obs_scale)
    net = mlp if scaling.identity else nn.Sequential(scaling, mlp)
    return ValueOperator(net, in_keys=["observation"])


def conjugate_gradient(Avp, b: torch.Tensor, iters: int = 10, residual_tol: float = 1e-10) -> torch.Tensor:
    """Solve A x = b for symmetric positive definite A given only v -> A v."""
    x = torch.zeros_like(b)
    r, p = b.clone(), b.clone()
    rr = r @ r
    for _ in range(iters):
        if rr < residual_tol:
            break
        Ap = Avp(p)
        alpha = rr / (p @ Ap)
        x += alpha * p
        r -= alpha * Ap
        rr_new = r @ r
        p = r + (rr_new / rr) * p
        rr = rr_new
    return x


def _flat(params) -> torch.Tensor:
    return torch.cat([p.reshape(-1) for p in params])


def _set_flat(params, vec: torch.Tensor) -> None:
    i = 0
    with torch.no_grad():
        for p in params:
            n = p.numel()
            p.copy_(vec[i : i + n].view_as(p))
            i += n


class TRPOLoss(LossModule):
    """Surrogate objective and KL of a batch: TensorDict in, TensorDict out.

    The batch holds ``observation``, ``action``, ``advantage`` and the behaviour policy's
    ``old_loc`` / ``old_scale``. Output: ``loss_objective`` = -L(theta) (eq. 7) and
    ``kl`` = mean KL(pi_old || pi_theta).
    """

    def __init__(self, actor: ProbabilisticActor):
        super().__init__()
        self.actor = actor

    def dist(self, td: TensorDictBase):
        out = self.actor.module[0](td.select("observation").clone(False))  # loc, scale
        return Independent(Normal(out["loc"], out["scale"]), 1)

    def forward(self, td: TensorDictBase) -> TensorDict:
        new = self.dist(td)
        old = Independent(Normal(td["old_loc"], td["old_scale"]), 1)
        ratio = torch.exp(new.log_prob(td["action"]) - old.log_prob(td["action"]))
        surr = (ratio * td["advantage"].reshape(ratio.shape)).mean()
        kl = kl_divergence(old, new).mean()
        return TensorDict({"loss_objective": -surr, "kl": kl}, batch_size=[])


class TRPO:
    """One TRPO update per call of :meth:`update` (see the module doc)."""

    def __init__(self, actor: ProbabilisticActor, value: ValueOperator, config: TRPOConfig = TRPOConfig()):
        self.actor, self.value, self.config = actor, value, config
        self.loss = TRPOLoss(actor)
        self.params = [p for p in actor.parameters() if p.requires_grad]
        # deactivate_vmap: V(s) and V(s') in two plain calls (vmap's setup costs more than the
        # 2 x 64 network at these batch sizes; the same values)
        self.gae = GAE(
            gamma=config.gamma, lmbda=config.gae_lambda, value_network=value, average_gae=False, deactivate_vmap=True
        )
        # fused: one kernel per Adam step over all tensors; PyTorch's default on CPU loops over
        # the tensors in Python, the value regression's main cost at these sizes
        self.vf_optim = torch.optim.Adam(value.parameters(), lr=config.vf_lr, fused=True)

    # --- pieces (public for the tests) ------------------------------------------------------
    def fisher_vector_product(self, td: TensorDictBase, v: torch.Tensor, damping: float | None = None) -> torch.Tensor:
        """(H + damping I) v with H the Hessian of the mean KL(pi_old || pi_theta) at theta = theta_old."""
        return self.fisher_vector_product_fn(td, damping)(v)

    def fisher_vector_product_fn(self, td: TensorDictBase, damping: float | None = None):
        """v -> (H + damping I) v for one batch: the KL and its gradient (with its graph) are
        built once, each product is then one backward pass through that gradient. (The
        Gauss-Newton form J^T M J through torch.func jvp/vjp gives the same numbers but
        measured 0.94x the time at 2048 samples and 1.6x at 64: kept double backward.)"""
        damping = self.config.cg_damping if damping is None else damping
        kl = self.loss(td)["kl"]
        g = _flat(torch.autograd.grad(kl, self.params, create_graph=True))

        def fvp(v: torch.Tensor) -> torch.Tensor:
            hv = torch.autograd.grad(g @ v, self.params, retain_graph=True)
            return _flat(hv) + damping * v

        return fvp

    def line_search(self, td: TensorDictBase, full_step: torch.Tensor, surr_old: float) -> dict:
        """Backtrack from the full step; accept only KL <= delta and an improved surrogate."""
        c = self.config
        theta0 = _flat([p.detach() for p in self.params]).clone()
        frac = 1.0
        for k in range(c.max_backtracks):
            _set_flat(self.params, theta0 + frac * full_step)
            with torch.no_grad():
                out = self.loss(td)
            surr, kl = -float(out["loss_objective"]), float(out["kl"])
            if kl <= c.max_kl and surr > surr_old:
                return {
                    "accepted": True,
                    "step_frac": frac,
                    "kl": kl,
                    "surrogate_gain": surr - surr_old,
                    "backtracks": k,
                }
            shrink = c.backtrack_coeff
            if c.kl_rescale_margin > 0 and kl > c.max_kl and math.isfinite(kl):
                # KL too large (not the surrogate): aim at margin x delta, but shrink at least 2 %
                # and at most by backtrack_coeff
                shrink = min(0.98, max(c.backtrack_coeff, (c.kl_rescale_margin * c.max_kl / kl) ** 0.5))
            frac *= shrink
        _set_flat(self.params, theta0)
        return {"accepted": False, "step_frac": 0.0, "kl": 0.0, "surrogate_gain": 0.0, "backtracks": c.max_backtracks}

    # --- the update ------------------------------------------------------------------------
    def policy_step(self, td: TensorDictBase) -> dict:
        """Steps 2 - 5 on a flat batch with ``advantage`` and ``old_loc``/``old_scale``."""
        c = self.config
        out = self.loss(td)
        surr_old = -float(out["loss_objective"].detach())
        g = _flat(torch.autograd.grad(-out["loss_objective"], self.params))
        if not torch.isfinite(g).all() or float(g @ g) == 0.0:
            return {"accepted": False, "step_frac": 0.0, "kl": 0.0, "surrogate_gain": 0.0, "backtracks": 0}
        fvp = self.fisher_vector_product_fn(td)
        x = conjugate_gradient(fvp, g, c.cg_iters, c.cg_residual_tol)
        xHx = float(x @ fvp(x))
        del fvp  # frees the KL gradient's graph before the line search
        full_step = (2.0 * c.max_kl / max(xHx, 1e-12)) ** 0.5 * x
        return self.line_search(td, full_step, surr_old)

    def update(self, batch: TensorDictBase) -> TensorDict:
        """One TRPO iteration on a collected batch (any batch shape, time last)."""
        c = self.config
        with torch.no_grad():
            self.gae(batch)
        flat = batch.reshape(-1)
        with torch.no_grad():
            d = self.actor.module[0](flat.select("observation").clone(False))
            flat.set("old_loc", d["loc"].detach())
            flat.set("old_scale", d["scale"].detach())
            adv = flat["advantage"]
            if c.normalize_advantage and adv.numel() > 1:
                adv = (adv - adv.mean()) / (adv.std() + 1e-8)
            flat.set("advantage", adv)
        stats = self.policy_step(flat)
        stats["value_loss"] = self.fit_value(flat)
        stats["std"] = float(self.actor.module[0].module.log_std.detach().exp().mean())
        return TensorDict({k: torch.as_tensor(float(v)) for k, v in stats.items()}, batch_size=[])

    def fit_value(self, flat: TensorDictBase) -> float:
        """Regress V on the GAE value targets; returns the last epoch's mean squared error."""
        c = self.config
        n = flat.shape[0]
        obs, target = flat["observation"], flat["value_target"].reshape(n, 1)
        mb = max(1, n // c.vf_minibatches)
        loss_val = 0.0
        g = torch.Generator().manual_seed(n)  # fixed, so the update is a function of the batch
        for _ in range(c.vf_epochs):
            perm = torch.randperm(n, generator=g)
            tot = 0.0
            for i in range(0, n, mb):
                idx = perm[i : i + mb]
                pred = self.value.module(obs[idx])
                loss = ((pred - target[idx]) ** 2).mean()
                self.vf_optim.zero_grad()
                loss.backward()
                self.vf_optim.step()
                tot += float(loss.detach()) * len(idx)
            loss_val = tot / n
        return loss_val

    # --- state ------------------------------------------------------------------------------
    def state_dict(self) -> dict:
        return {
            "actor": self.actor.state_dict(),
            "value": self.value.state_dict(),
            "vf_optim": self.vf_optim.state_dict(),
        }

    def load_state_dict(self, sd: dict) -> None:
        self.actor.load_state_dict(sd["actor"])
        self.value.load_state_dict(sd["value"])
        self.vf_optim.load_state_dict(sd["vf_optim"])
