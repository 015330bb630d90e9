"""TRPO pieces (bcfrepl.rl.trpo): CG, Fisher-vector products, line search, learning a tiny problem."""

import numpy as np
import pytest
import torch
from tensordict import TensorDict

from bcfrepl.rl.trpo import TRPO, TRPOConfig, _flat, _set_flat, conjugate_gradient, make_actor, make_value


def test_conjugate_gradient_solves_spd_system():
    g = torch.Generator().manual_seed(0)
    M = torch.randn(12, 12, generator=g, dtype=torch.float64)
    A = M @ M.T + 12 * torch.eye(12, dtype=torch.float64)
    b = torch.randn(12, generator=g, dtype=torch.float64)
    x = conjugate_gradient(lambda v: A @ v, b, iters=30, residual_tol=1e-24)
    assert torch.allclose(x, torch.linalg.solve(A, b), atol=1e-9)
    # a few iterations only reduce the residual, they do not solve
    x3 = conjugate_gradient(lambda v: A @ v, b, iters=2)
    assert torch.linalg.norm(A @ x3 - b) < torch.linalg.norm(b)
    assert not torch.allclose(x3, torch.linalg.solve(A, b), atol=1e-6)


def _tiny(obs_dim=2, act_dim=2, n=64, seed=0):
    torch.manual_seed(seed)
    cfg = TRPOConfig(hidden=(5,), init_last_layer_scale=1.0, init_log_std=-0.3)
    actor = make_actor(obs_dim, act_dim, cfg)
    trpo = TRPO(actor, make_value(obs_dim, cfg), cfg)
    obs = torch.randn(n, obs_dim)
    with torch.no_grad():
        d = actor.module[0](TensorDict({"observation": obs}, [n]))
    td = TensorDict(
        {
            "observation": obs,
            "action": d["loc"] + 0.5 * torch.randn(n, act_dim),
            "advantage": torch.randn(n, 1),
            "old_loc": d["loc"],
            "old_scale": d["scale"],
        },
        [n],
    )
    return trpo, td


def test_fisher_vector_product_equals_hessian_of_kl():
    from torch.distributions import Independent, Normal, kl_divergence
    from torch.func import functional_call, hessian

    trpo, td = _tiny()
    net = trpo.actor.module[0].module  # the plain nn.Module obs -> (loc, scale)
    named = [(n, p) for n, p in net.named_parameters()]
    assert [p for _, p in named] == trpo.params  # same parameters, same order
    theta0 = _flat([p.detach() for _, p in named]).clone()
    old = Independent(Normal(td["old_loc"], td["old_scale"]), 1)

    def kl(vec):  # mean KL(pi_old || pi_theta), written independently of TRPOLoss
        params, i = {}, 0
        for n, p in named:
            params[n] = vec[i : i + p.numel()].view_as(p)
            i += p.numel()
        loc, scale = functional_call(net, params, (td["observation"],))
        return kl_divergence(old, Independent(Normal(loc, scale), 1)).mean()

    H = hessian(kl)(theta0)
    v = torch.randn_like(theta0)
    fvp = trpo.fisher_vector_product(td, v, damping=0.0)
    assert torch.allclose(fvp, H @ v, rtol=1e-4, atol=1e-6)
    fvp_d = trpo.fisher_vector_product(td, v, damping=0.1)
    assert torch.allclose(fvp_d, H @ v + 0.1 * v, rtol=1e-4, atol=1e-6)
    assert float(v @ (H @ v)) > 0  # the KL Hessian is positive semi-definite at theta_old
    assert float(H.abs().max()) > 1e-3  # and not trivially zero


@pytest.mark.parametrize("scale", [1.0, 30.0, 1000.0])
def test_line_search_never_accepts_kl_above_delta(scale):
    trpo, td = _tiny(seed=1)
    out = trpo.loss(td)
    surr_old = -float(out["loss_objective"].detach())
    g = _flat(torch.autograd.grad(-out["loss_objective"], trpo.params))
    theta0 = _flat([p.detach() for p in trpo.params]).clone()
    res = trpo.line_search(td, scale * g / g.norm(), surr_old)
    with torch.no_grad():
        kl = float(trpo.loss(td)["kl"])
    assert kl <= trpo.config.max_kl + 1e-12
    if res["accepted"]:
        assert res["kl"] <= trpo.config.max_kl
        assert -float(trpo.loss(td)["loss_objective"]) > surr_old
    else:
        assert torch.equal(_flat([p.detach() for p in trpo.params]), theta0)
    if scale == 1000.0:
        assert not res["accepted"]  # 0.8^9 x 1000 is still far outside the trust region


def test_line_search_rescales_a_step_slightly_outside_the_trust_region():
    """A full step whose exact KL is 1.2 delta: plain backtracking keeps 0.8 of it, the
    KL-rescaled search ~0.9 (the quadratic model's sqrt(0.98 / 1.2)); both stay inside delta."""
    res = {}
    for margin in (0.0, 0.98):
        trpo, td = _tiny(seed=1)
        trpo.config = TRPOConfig(**{**trpo.config.to_dict(), "kl_rescale_margin": margin})
        out = trpo.loss(td)
        surr_old = -float(out["loss_objective"].detach())
        g = _flat(torch.autograd.grad(-out["loss_objective"], trpo.params))
        theta0 = _flat([p.detach() for p in trpo.params]).clone()
        d = g / g.norm()

        def kl_at(t, trpo=trpo, theta0=theta0, d=d, td=td):
            _set_flat(trpo.params, theta0 + t * d)
            with torch.no_grad():
                return float(trpo.loss(td)["kl"])

        lo, hi = 0.0, 1.0
        while kl_at(hi) < 1.2 * trpo.config.max_kl:
            hi *= 2
        for _ in range(60):  # bisection: exact KL of the full step = 1.2 delta
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if kl_at(mid) < 1.2 * trpo.config.max_kl else (lo, mid)
        _set_flat(trpo.params, theta0)
        res[margin] = trpo.line_search(td, hi * d, surr_old)
        assert res[margin]["accepted"] and res[margin]["kl"] <= trpo.config.max_kl
    assert res[0.0]["step_frac"] == pytest.approx(0.8)
    assert 0.85 < res[0.98]["step_frac"] < 0.95
    assert res[0.98]["kl"] > res[0.0]["kl"]  # more of the trust region used


def test_line_search_rejects_a_step_that_worsens_the_surrogate():
    trpo, td = _tiny(seed=2)
    out = trpo.loss(td)
    surr_old = -float(out["loss_objective"].detach())
    g = _flat(torch.autograd.grad(-out["loss_objective"], trpo.params))
    theta0 = _flat([p.detach() for p in trpo.params]).clone()
    res = trpo.line_search(td, -1e-3 * g / g.norm(), surr_old)  # downhill: tiny KL, worse surrogate
    assert not res["accepted"]
    assert torch.equal(_flat([p.detach() for p in trpo.params]), theta0)


def test_policy_step_respects_trust_region():
    trpo, td = _tiny(seed=3, n=256)
    before = [p.detach().clone() for p in trpo.params]
    res = trpo.policy_step(td)
    assert res["accepted"]
    assert 0 < res["kl"] <= trpo.config.max_kl
    assert any(not torch.equal(a, b.detach()) for a, b in zip(before, trpo.params))


def test_trpo_learns_a_tiny_bandit_quickly():
    from torchrl.collectors import Collector
    from torchrl.data import Bounded, Composite, Unbounded
    from torchrl.envs import EnvBase

    class Bandit(EnvBase):
        batch_locked = True

        def __init__(self, n):
            super().__init__(batch_size=torch.Size([n]))
            self.observation_spec = Composite(observation=Unbounded((n, 1)), shape=(n,))
            self.action_spec = Bounded(-5.0, 5.0, shape=(n, 1))
            self.reward_spec = Unbounded((n, 1))

        def _reset(self, td=None, **kw):
            n = self.batch_size[0]
            z = torch.zeros(n, 1, dtype=torch.bool)
            return TensorDict(
                {"observation": torch.ones(n, 1), "done": z, "terminated": z.clone(), "truncated": z.clone()},
                self.batch_size,
            )

        def _step(self, td):
            n = self.batch_size[0]
            o = torch.ones(n, 1, dtype=torch.bool)
            r = -((td["action"] - 1.5) ** 2)
            return TensorDict(
                {
                    "observation": torch.ones(n, 1),
                    "reward": r,
                    "done": o,
                    "terminated": o.clone(),
                    "truncated": torch.zeros_like(o),
                },
                self.batch_size,
            )

        def _set_seed(self, seed):
            pass

    torch.manual_seed(0)
    env = Bandit(128)
    cfg = TRPOConfig(max_kl=0.01, hidden=(16, 16))
    actor = make_actor(1, 1, cfg, spec=env.action_spec)
    trpo = TRPO(actor, make_value(1, cfg), cfg)
    col = Collector(env, actor, frames_per_batch=128, total_frames=-1, auto_register_policy_transforms=False)
    returns = []
    for _ in range(40):
        b = col.rollout()
        returns.append(float(b["next", "reward"].mean()))
        trpo.update(b)
    col.shutdown()
    mean = float(actor.module[0](TensorDict({"observation": torch.ones(1, 1)}, [1]))["loc"])
    assert np.mean(returns[-5:]) > np.mean(returns[:5]) + 1.0
    assert abs(mean - 1.5) < 0.3
