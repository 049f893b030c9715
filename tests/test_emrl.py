"""Tests of the EM-RL loss, Eqs. (12)-(13) (the reward and return, Eqs. (11), (14):
test_metrics_emrl_return.py)."""

import math

import pytest
import torch
from tensordict import TensorDict

from b4lc_torch.modules import CFVNetwork, RBFBasis
from b4lc_torch.objectives import EMRLLoss


def _net2():
    """A CFV network with exactly 2 features (theta in R^2)."""
    return CFVNetwork(RBFBasis(centers_per_dim=(2, 1, 1)))


# -------------------------------------------------------------- Eq. (12)/(13)
def _hand_made_loss(num_best=3, **kw):
    net = _net2()
    loss = EMRLLoss(net, num_best=num_best, explore_scale=0.5, seed=0, **kw)
    return net, loss


BATCH1 = (torch.tensor([[1.0, 0.0], [0.0, 1.0], [2.0, 2.0]]), torch.tensor([5.0, 1.0, 2.0]))
BATCH2 = (torch.tensor([[3.0, 1.0], [-1.0, -1.0]]), torch.tensor([4.0, 0.5]))


def test_update_matches_eq12_by_hand_with_best_sigma_over_all_episodes():
    net, loss = _hand_made_loss(num_best=3)
    assert torch.equal(net.theta.detach(), torch.zeros(2))
    # update 1: 3 episodes, all 3 count
    loss.add_episodes(*BATCH1)
    d1 = loss.update()
    theta1 = torch.tensor([(5 * 1 + 1 * 0 + 2 * 2) / 8, (5 * 0 + 1 * 1 + 2 * 2) / 8])
    torch.testing.assert_close(net.theta.detach(), theta1)
    torch.testing.assert_close(d1["theta"], theta1)
    assert d1["num_selected"] == 3 and d1["update_count"] == 1
    # update 2: 5 episodes stored, only the 3 best count: A (old, R=5), D (R=4), C (old, R=2)
    loss.add_episodes(*BATCH2)
    assert loss.num_episodes == 5
    d2 = loss.update()
    A, C, D = torch.tensor([1.0, 0.0]), torch.tensor([2.0, 2.0]), torch.tensor([3.0, 1.0])
    num = (A - theta1) * 5 + (D - theta1) * 4 + (C - theta1) * 2  # <(theta_k - theta_e) R>, Eq. (13)
    theta2 = theta1 + num / (5 + 4 + 2)  # Eq. (12)
    torch.testing.assert_close(net.theta.detach(), theta2)
    torch.testing.assert_close(theta2, torch.tensor([21 / 11, 8 / 11]))
    assert d2["selected_episode_id"].tolist() == [0, 3, 2]
    assert loss.memory["iteration"].tolist() == [0, 0, 0, 1, 1]
    torch.testing.assert_close(d2["selected_return"], torch.tensor([5.0, 4.0, 2.0]))
    torch.testing.assert_close(d2["delta_inf"], (theta2 - theta1).abs().max())


def test_memory_window_uses_only_the_last_updates_episodes():
    """memory_updates=1: the best sigma among the latest update's episodes only, so the
    old lucky A (R=5) no longer counts in update 2; forward() (the optimiser path) agrees."""
    net, loss = _hand_made_loss(num_best=3, memory_updates=1)
    loss.add_episodes(*BATCH1)
    loss.update()
    theta1 = net.theta.detach().clone()
    loss.add_episodes(*BATCH2)
    target = theta1 + ((BATCH2[0] - theta1) * BATCH2[1][:, None]).sum(0) / BATCH2[1].sum()
    out = loss()
    torch.testing.assert_close(0.5 * (theta1 - target).pow(2).sum(), out["loss_emrl"])
    d2 = loss.update()
    torch.testing.assert_close(net.theta.detach(), target)
    assert d2["selected_episode_id"].tolist() == [3, 4] and d2["num_episodes"] == 5
    with pytest.raises(ValueError, match="memory_updates"):
        EMRLLoss(_net2(), memory_updates=0)


def test_fewer_episodes_than_sigma_and_empty_memory():
    net, loss = _hand_made_loss(num_best=10)
    with pytest.raises(RuntimeError):
        loss.update()
    loss.add_episodes(*BATCH1)
    loss.update()
    torch.testing.assert_close(net.theta.detach(), torch.tensor([9 / 8, 5 / 8]))


def test_sgd_lr1_step_equals_update():
    net_a, loss_a = _hand_made_loss(num_best=3, explore_decay=0.5)
    net_b, loss_b = _hand_made_loss(num_best=3, explore_decay=0.5)
    opt = torch.optim.SGD(loss_b.parameters(), lr=1.0)
    assert [p is net_b.theta for p in loss_b.parameters()] == [True]
    for batch in (BATCH1, BATCH2):
        loss_a.add_episodes(*batch)
        loss_b.add_episodes(*batch)
        theta_e = net_b.theta.detach().clone()
        loss_a.update()
        out = loss_b(loss_b.memory)
        assert out["loss_emrl"].ndim == 0 and out["loss_emrl"].requires_grad
        out["loss_emrl"].backward()
        # gradient is theta - theta_target
        torch.testing.assert_close(net_b.theta.grad, theta_e - net_a.theta.detach())
        opt.step()
        opt.zero_grad()
        loss_b.post_step()
        torch.testing.assert_close(net_b.theta.detach(), net_a.theta.detach(), rtol=0, atol=1e-6)
        assert loss_b.update_count == loss_a.update_count
        assert loss_b.explore_scale == loss_a.explore_scale
        assert loss_b.last_delta_inf == pytest.approx(loss_a.last_delta_inf, abs=1e-6)
    # loss() with no tensordict uses the whole memory too
    out_none, out_mem = loss_b(), loss_b(loss_b.memory)
    torch.testing.assert_close(out_none["loss_emrl"], out_mem["loss_emrl"])
    with pytest.raises(RuntimeError):
        _hand_made_loss()[1].post_step()


def test_set_keys_and_forward_on_arbitrary_batch():
    net, loss = _hand_made_loss(num_best=3)
    loss.set_keys(theta=("cfv", "theta"), episode_return="R")
    assert loss.in_keys == [("cfv", "theta"), "R"]
    assert ("cfv", "theta") in loss.memory.keys(include_nested=True)
    td = TensorDict(
        {("cfv", "theta"): torch.cat([BATCH1[0], BATCH2[0]]).reshape(5, 1, 2), "R": torch.cat([BATCH1[1], BATCH2[1]]).reshape(5, 1)},
        batch_size=[5, 1],
    )
    out = loss(td)
    # theta_e = 0: target = weighted mean of the 3 best (A, D, C)
    target = torch.tensor([21 / 11, 8 / 11])
    torch.testing.assert_close(out["loss_emrl"], 0.5 * (target**2).sum())
    torch.testing.assert_close(out["return_best"], torch.tensor(5.0))
    loss.add_episodes(td)
    assert loss.num_episodes == 5
    with pytest.raises(ValueError):
        loss.set_keys(not_a_key="x")
    loss.set_keys(theta=None)
    assert loss.tensor_keys.theta == "theta"


def test_memory_cap_evicts_worst_and_keeps_update_exact():
    net_a, loss_a = _hand_made_loss(num_best=3)
    net_b, loss_b = _hand_made_loss(num_best=3, max_episodes=3)
    for batch in (BATCH1, BATCH2):
        loss_a.add_episodes(*batch)
        loss_b.add_episodes(*batch)
        loss_a.update()
        loss_b.update()
    assert loss_b.num_episodes == 3 and loss_b.memory["episode_id"].tolist() == [0, 2, 3]
    assert torch.equal(net_a.theta, net_b.theta)
    with pytest.raises(ValueError):
        _hand_made_loss(num_best=3, max_episodes=2)


@pytest.mark.parametrize("bad", [0.0, -1.0, float("nan"), float("inf")])
def test_non_positive_or_non_finite_returns_raise(bad):
    net, loss = _hand_made_loss()
    with pytest.raises(ValueError, match="finite|positive"):
        loss.add_episodes(BATCH1[0], torch.tensor([1.0, bad, 2.0]))
    assert loss.num_episodes == 0
    td = TensorDict({"theta": BATCH1[0], "episode_return": torch.tensor([1.0, 2.0, bad])}, [3])
    with pytest.raises(ValueError):
        loss(td)


# ------------------------------------------------------------- exploration
def test_exploration_shape_scale_decay_and_floor():
    net = CFVNetwork(RBFBasis((3, 3, 3)))
    loss = EMRLLoss(net, num_best=2, explore_scale=1.0, explore_decay=0.5, min_scale=0.1, seed=3)
    eps = loss.explore(4000)
    assert eps.shape == (4000, 27)
    assert eps.std().item() == pytest.approx(1.0, rel=0.03)
    assert eps.mean().abs().item() < 0.02
    for i in range(8):
        loss.add_episodes(loss.explore(2), torch.tensor([1.0, 2.0]))
        loss.update()
        assert loss.explore_scale == max(0.5 ** (i + 1), 0.1)
    assert loss.explore_scale == 0.1
    eps = loss.explore(4000) - net.theta.detach()
    assert eps.std().item() == pytest.approx(0.1, rel=0.03)
    for kw in ({"min_scale": 0.0}, {"explore_scale": 0.0}, {"explore_decay": 1.5}, {"num_best": 0}):
        with pytest.raises(ValueError):
            EMRLLoss(CFVNetwork(RBFBasis((2, 1, 1))), **kw)


# --------------------------------------------------------- black-box problem
THETA_STAR = torch.tensor([0.5, -0.3, 0.8])


def _blackbox_return(theta):
    return torch.exp(-(theta - THETA_STAR).abs()).sum(-1)


class _Vec(torch.nn.Module):
    def __init__(self, n=3):
        super().__init__()
        self.theta = torch.nn.Parameter(torch.zeros(n))


def _make(seed=0):
    pol = _Vec()
    return pol, EMRLLoss(pol, num_best=4, explore_scale=0.5, explore_decay=0.9, min_scale=1e-3, seed=seed)


def _train(loss, n_updates, K=8):
    thetas = []
    for _ in range(n_updates):
        th = loss.explore(K)
        loss.add_episodes(th, _blackbox_return(th))
        loss.update()
        thetas.append(loss.theta_param.detach().clone())
    return thetas


def test_same_seed_same_sequence_and_learning_improves():
    pol1, l1 = _make(seed=0)
    pol2, l2 = _make(seed=0)
    pol3, l3 = _make(seed=1)
    s1, s2, s3 = _train(l1, 40), _train(l2, 40), _train(l3, 40)
    assert all(torch.equal(a, b) for a, b in zip(s1, s2))
    assert not torch.equal(s1[0], s3[0])
    r0 = _blackbox_return(torch.zeros(3)).item()
    r_final = _blackbox_return(s1[-1]).item()
    assert r0 == pytest.approx(math.exp(-0.5) + math.exp(-0.3) + math.exp(-0.8))
    assert r_final > 2.9 > r0 + 1.0  # max is 3
    assert (s1[-1] - THETA_STAR).abs().max() < 0.05


def test_convergence_stop():
    pol, loss = _make(seed=2)
    assert not loss.converged(1.0)
    for it in range(300):
        th = loss.explore(8)
        loss.add_episodes(th, _blackbox_return(th))
        loss.update()
        if loss.converged(1e-4, patience=5):
            break
    assert loss.converged(1e-4, patience=5) and it < 299
    assert loss.last_delta_inf < 1e-4 and all(d < 1e-4 for d in loss.delta_history[-5:])
    assert len(loss.delta_history) == loss.update_count == it + 1
    assert _blackbox_return(pol.theta.detach()) > 2.99
    # with no new episode among the best, theta_{e+1} = theta_e (Algorithm 1 stop)
    theta = pol.theta.detach().clone()
    loss.update()
    torch.testing.assert_close(pol.theta.detach(), theta)
    assert loss.converged(1e-5)
    with pytest.raises(ValueError):
        loss.converged(1e-5, patience=0)


# ------------------------------------------------------------------- state
def test_state_dict_roundtrip_and_exact_resume(tmp_path):
    pol_ref, ref = _make(seed=5)
    seq_ref = _train(ref, 12)

    pol_a, run_a = _make(seed=5)
    seq_a = _train(run_a, 6)
    sd = run_a.state_dict()
    extra = sd["_extra_state"]
    assert extra["generator_state"].dtype == torch.uint8
    assert extra["update_count"] == 6 and extra["memory_theta"].shape == (48, 3)
    assert isinstance(extra["explore_scale"], float)
    path = tmp_path / "emrl.pt"
    torch.save(sd, path)
    loaded = torch.load(path)  # default weights_only=True

    pol_b, run_b = _make(seed=123)  # different seed: everything must come from the state
    run_b.load_state_dict(loaded)
    assert torch.equal(pol_b.theta, pol_a.theta)
    assert run_b.update_count == 6 and run_b.explore_scale == run_a.explore_scale
    assert (run_b.memory == run_a.memory).all()
    seq_b = _train(run_b, 6)
    assert all(torch.equal(x, y) for x, y in zip(seq_a + seq_b, seq_ref))
    assert (run_b.memory == ref.memory).all()
    assert run_b.last_delta_inf == ref.last_delta_inf
    assert run_b.delta_history == ref.delta_history
