"""Tests of the CFV reflex network, Eq. (10): a = theta^T Phi(s)."""

import pytest
import torch
from tensordict import TensorDict

from b4lc_torch.modules import CFVNetwork, RBFBasis, make_cfv_module


def _states(*batch, n_legs=2, seed=0):
    g = torch.Generator().manual_seed(seed)
    u = torch.rand(*batch, n_legs, 3, generator=g)
    lo = torch.tensor([-0.3, 0.0, 0.0])
    hi = torch.tensor([0.3, 2.0, 1.0])
    return lo + (hi - lo) * (1.4 * u - 0.2)  # a bit outside the grid too


def test_rbf_shape_sum_and_buffers():
    basis = RBFBasis(centers_per_dim=(4, 3, 2), low=(-0.3, 0.0, 0.0), high=(0.3, 2.0, 1.0))
    assert basis.n_features == 24
    assert basis.centers.shape == (24, 3)
    assert list(basis.parameters()) == []
    assert {n for n, _ in basis.named_buffers()} == {"centers", "widths"}
    s = _states(7, 5)
    phi = basis(s)
    assert phi.shape == (7, 5, 2, 24)
    assert (phi >= 0).all()
    torch.testing.assert_close(phi.sum(-1), torch.ones(7, 5, 2))
    # widths proportional to spacing
    torch.testing.assert_close(basis.widths, torch.tensor([0.2, 1.0, 1.0]))
    wide = RBFBasis(centers_per_dim=(4, 3, 2), width_factor=2.0)
    torch.testing.assert_close(wide.widths, 2.0 * basis.widths)


def test_rbf_numerically_safe_far_from_grid():
    basis = RBFBasis(centers_per_dim=(3, 3, 3), width_factor=0.2)
    s = torch.tensor([[1e3, -1e3, 50.0], [0.0, 1.0, 0.5]])
    phi = basis(s)
    assert torch.isfinite(phi).all()
    torch.testing.assert_close(phi.sum(-1), torch.ones(2))
    # far away, the nearest (corner) centre takes all the mass
    corner = torch.argmin(((basis.centers - torch.tensor([0.3, 0.0, 1.0])) ** 2).sum(-1))
    assert phi[0].argmax() == corner
    assert phi[0, corner] > 0.999


def test_rbf_peaks_at_centre():
    basis = RBFBasis(centers_per_dim=(5, 5, 3))
    phi = basis(basis.centers)  # [F, F]: row j evaluated at centre j
    assert torch.equal(phi.argmax(-1), torch.arange(basis.n_features))
    # an interior feature, as a function of s, is maximal at its own centre
    j = 2 * 15 + 2 * 3 + 1  # grid index (2, 2, 1): middle of the grid
    c = basis.centers[j]
    torch.testing.assert_close(c, torch.tensor([0.0, 1.0, 0.5]))
    g = torch.Generator().manual_seed(1)
    offsets = (torch.rand(200, 3, generator=g) - 0.5) * basis.widths * 2
    assert (basis(c + offsets)[:, j] < basis(c)[j]).all()


def test_cfv_shapes_and_linearity_in_theta():
    net = CFVNetwork(RBFBasis((3, 3, 3)), output_scale=20.0, max_torque=5.0)
    assert net.theta.shape == (27,)
    assert [p is net.theta for p in net.parameters()] == [True]
    s = _states(6)
    g = torch.Generator().manual_seed(3)
    t1, t2 = torch.randn(27, generator=g), torch.randn(27, generator=g)
    a1 = net(s, t1, clamp=False)
    a2 = net(s, t2, clamp=False)
    assert a1.shape == (6, 2)
    torch.testing.assert_close(net(s, t1 + t2, clamp=False), a1 + a2)
    torch.testing.assert_close(net(s, 3.0 * t1, clamp=False), 3.0 * a1)
    # explicit theta^T Phi(s) with output scale
    torch.testing.assert_close(a1, 20.0 * net.features(s) @ t1)
    # clamp
    big = net(s, 100 * t1)
    assert big.abs().max() <= 5.0 and torch.isclose(big.abs().max(), torch.tensor(5.0))
    # default theta is the parameter, zeros at init
    assert torch.equal(net(s), torch.zeros(6, 2))
    with torch.no_grad():
        net.theta.copy_(t1)
    torch.testing.assert_close(net(s, clamp=False), a1)


def test_cfv_legs_are_independent_rows_with_shared_theta():
    net = CFVNetwork(RBFBasis((3, 3, 3)), init_std=1.0, seed=0)
    s = _states(4)
    a = net(s)
    swapped = net(s.flip(-2))
    torch.testing.assert_close(swapped, a.flip(-1))
    with pytest.raises(ValueError):
        net(torch.zeros(4, 3, 3))


def test_cfv_batched_theta_equals_loop():
    net = CFVNetwork(RBFBasis((4, 3, 3)), output_scale=2.0)
    K, T = 5, 7
    g = torch.Generator().manual_seed(4)
    thetas = torch.randn(K, net.n_features, generator=g)
    s = _states(K, T)
    a = net(s, thetas)
    assert a.shape == (K, T, 2)
    for k in range(K):
        torch.testing.assert_close(a[k], net(s[k], thetas[k]), rtol=0, atol=1e-6)
    s1 = _states(K)
    a1 = net(s1, thetas)
    assert a1.shape == (K, 2)
    for k in range(K):
        torch.testing.assert_close(a1[k], net(s1[k], thetas[k]), rtol=0, atol=1e-6)
    with pytest.raises(ValueError):
        net(s1, thetas[:3])


def test_second_output_is_its_own_linear_map_of_the_same_features():
    one = CFVNetwork(RBFBasis((2, 5, 2)), output_scale=2.0, max_torque=60.0)
    two = CFVNetwork(RBFBasis((2, 5, 2)), n_outputs=2, output_scale=(2.0, 0.01), max_torque=(60.0, 0.02))
    assert two.n_params == 2 * two.n_features == 40
    K = 3
    g = torch.Generator().manual_seed(5)
    thetas = torch.randn(K, 40, generator=g) * torch.tensor([1.0] * 20 + [5.0] * 20)
    s = _states(K)
    a = two(s, thetas)
    assert a.shape == (K, 2, 2)
    torch.testing.assert_close(a[..., 0], one(s, thetas[:, :20]))            # output 0: the ankle
    raw = (two.features(s) * thetas[:, None, 20:]).sum(-1) * 0.01
    torch.testing.assert_close(a[..., 1], raw.clamp(-0.02, 0.02))            # own scale and clamp
    assert (a[..., 1].abs() == 0.02).any()
    torch.testing.assert_close(two(s, thetas, clamp=False)[..., 1], raw)
    with pytest.raises(ValueError, match="theta must end with dim 40"):
        two(s, thetas[:, :20])
    with pytest.raises(ValueError, match="output_scale must have 2 entries"):
        CFVNetwork(n_outputs=2, output_scale=(1.0, 2.0, 3.0))


def test_random_init_is_seeded():
    a = CFVNetwork(init_std=0.5, seed=7).theta
    b = CFVNetwork(init_std=0.5, seed=7).theta
    c = CFVNetwork(init_std=0.5, seed=8).theta
    assert torch.equal(a, b) and not torch.equal(a, c)


def test_tensordict_module_reads_per_env_theta():
    net = CFVNetwork(RBFBasis((3, 3, 3)), init_std=0.3, seed=1)
    mod = make_cfv_module(net)
    K = 4
    s = _states(K)
    thetas = torch.randn(K, net.n_features, generator=torch.Generator().manual_seed(0))
    td = TensorDict({("cfv", "state"): s, ("cfv", "theta"): thetas}, batch_size=[K])
    out = mod(td)
    torch.testing.assert_close(out["cfv", "action"], net(s, thetas))
    # without a theta entry, the network's own theta is used
    td2 = TensorDict({("cfv", "state"): s}, batch_size=[K])
    torch.testing.assert_close(mod(td2)["cfv", "action"], net(s))
    # custom keys, no theta key
    mod3 = make_cfv_module(net, in_key="obs", out_key="torque", theta_key=None)
    assert mod3.in_keys == ["obs"]
    torch.testing.assert_close(mod3(TensorDict({"obs": s}, [K]))["torque"], net(s))
