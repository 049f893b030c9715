"""Tests for the generic particle swarm optimiser (paper Eq. (2)-(4))."""

import math

import pytest
import torch

from b4lc_torch.optim import (
    PAPER_BOUNDS,
    ConstantInertia,
    LinearInertia,
    ParticleSwarm,
    SwitchInertia,
    make_inertia,
    reflect_into_box,
)


def neg_sphere(x: torch.Tensor) -> torch.Tensor:
    return -(x**2).sum(-1)


def neg_rastrigin(x: torch.Tensor) -> torch.Tensor:
    return -(10 * x.shape[-1] + (x**2 - 10 * torch.cos(2 * math.pi * x)).sum(-1))


def make(dim: int = 3, half_width: float = 5.0, **kwargs) -> ParticleSwarm:
    return ParticleSwarm([-half_width] * dim, [half_width] * dim, **kwargs)


def trajectory(pso: ParticleSwarm, fn, n_iterations: int) -> list[torch.Tensor]:
    positions = []
    for _ in range(n_iterations):
        positions.append(pso.ask())
        pso.tell(fn(pso.ask()))
    return positions


def assert_same_state(a: ParticleSwarm, b: ParticleSwarm) -> None:
    for key in ("position", "velocity", "best_position", "best_fitness", "fitness"):
        assert torch.equal(a.swarm[key], b.swarm[key]), key
    assert torch.equal(a.best_position, b.best_position)
    assert torch.equal(a.best_fitness, b.best_fitness)
    assert a.iteration == b.iteration


# ------------------------------------------------------------------ optimisation
@pytest.mark.parametrize("dim", [3, 5])
def test_finds_sphere_maximum(dim):
    pso = make(dim, n_particles=30, seed=1)
    best_x, best_f = pso.run(neg_sphere, 200)
    assert best_x.abs().max() < 1e-4
    assert best_f > -1e-8


@pytest.mark.parametrize("dim", [2, 3])
def test_finds_rastrigin_maximum(dim):
    pso = make(dim, half_width=5.12, n_particles=60, seed=3, inertia=LinearInertia(n_iterations=300))
    best_x, best_f = pso.run(neg_rastrigin, 400)
    assert best_x.abs().max() < 1e-3
    assert best_f > -1e-4


def test_default_bounds_are_eq4():
    assert PAPER_BOUNDS.names == ("T_a1", "T_a2", "A_a", "T_h1", "T_h2", "A_h")
    pso = ParticleSwarm(n_particles=8)
    x = pso.ask()
    assert x.shape == (8, 6) and x.dtype == torch.float64
    assert (x >= torch.tensor(PAPER_BOUNDS.lower)).all() and (x <= torch.tensor(PAPER_BOUNDS.upper)).all()


def test_one_update_matches_eq2_and_eq3():
    pso = make(4, n_particles=6, seed=7, inertia=SwitchInertia(w_global=0.9, w_local=0.4, switch_iteration=1),
               c1=1.3, c2=0.7, vmax_fraction=10.0)
    before = pso.swarm
    fitness = neg_sphere(pso.ask())
    generator = torch.Generator()
    generator.set_state(pso.state_dict()["rng_state"])
    pso.tell(fitness)
    b_g = before["position"][int(fitness.argmax())]
    r1 = torch.rand((6, 4), generator=generator, dtype=torch.float64)
    r2 = torch.rand((6, 4), generator=generator, dtype=torch.float64)
    x = before["position"]
    v = 0.9 * before["velocity"] + 1.3 * r1 * (x - x) + 0.7 * r2 * (b_g - x)
    expected_x, expected_v = reflect_into_box(x + v, v, torch.full((4,), -5.0), torch.full((4,), 5.0))
    assert torch.allclose(pso.swarm["position"], expected_x) and torch.allclose(pso.swarm["velocity"], expected_v)
    assert torch.equal(pso.best_position, b_g) and pso.iteration == 1


# ------------------------------------------------------------------------ bounds
@pytest.mark.parametrize("rule", ["clamp", "reflect"])
def test_positions_never_leave_the_box(rule):
    lower = torch.tensor([-1.0, 0.0, 2.0, -3.0], dtype=torch.float64)
    upper = torch.tensor([1.0, 0.5, 9.0, -2.9], dtype=torch.float64)
    pso = ParticleSwarm(lower, upper, n_particles=16, bound_handling=rule, vmax_fraction=1e6, inertia=1.5, seed=0)
    fns = [lambda x: x.sum(-1), lambda x: -x.sum(-1), lambda x: torch.rand(x.shape[0], dtype=x.dtype)]
    for i in range(300):
        x = pso.ask()
        assert (x >= lower).all() and (x <= upper).all(), f"iteration {i}"
        pso.tell(fns[i // 100](x))


def test_reflect_handles_huge_steps():
    f64 = dict(dtype=torch.float64)
    lower, upper = torch.tensor([0.0], **f64), torch.tensor([1.0], **f64)
    x = torch.tensor([1.3, -0.2, 2.3, 1e12 + 0.25, 3.75, 0.5], **f64)
    inside, v = reflect_into_box(x, torch.ones(6, **f64), lower, upper)
    assert torch.allclose(inside, torch.tensor([0.7, 0.2, 0.3, 0.25, 0.25, 0.5], **f64))
    assert torch.equal(v, torch.tensor([-1.0, -1.0, 1.0, 1.0, -1.0, 1.0], **f64))


def test_clamp_zeroes_velocity_of_clamped_components():
    pso = ParticleSwarm([0.0, 0.0], [1.0, 1.0], bound_handling="clamp", vmax_fraction=100.0, seed=2)
    pso.tell(pso.ask().sum(-1))
    x, v = pso.swarm["position"], pso.swarm["velocity"]
    on_wall = (x == 0.0) | (x == 1.0)
    assert on_wall.any() and (v[on_wall] == 0).all()


def test_velocity_is_clamped_to_vmax_fraction():
    pso = ParticleSwarm([0.0, 0.0], [1.0, 4.0], vmax_fraction=0.1, inertia=2.0, seed=0)
    vmax = torch.tensor([0.1, 0.4], dtype=torch.float64)
    for _ in range(30):
        assert (pso.swarm["velocity"].abs() <= vmax).all()
        pso.tell(neg_sphere(pso.ask()))


# ------------------------------------------------------------------- determinism
def test_same_seed_same_trajectory_different_seed_differs():
    runs = [trajectory(make(seed=s, n_particles=10), neg_rastrigin, 40) for s in (5, 5, 6)]
    assert all(torch.equal(a, b) for a, b in zip(runs[0], runs[1]))
    assert not torch.equal(runs[0][0], runs[2][0])


def test_resume_from_checkpoint_is_exact(tmp_path):
    settings = dict(n_particles=12, inertia=SwitchInertia(switch_iteration=25), bound_handling="reflect")
    full = make(seed=11, **settings)
    trajectory(full, neg_rastrigin, 50)

    first = make(seed=11, **settings)
    trajectory(first, neg_rastrigin, 20)
    torch.save(first.state_dict(), tmp_path / "pso.pt")
    resumed = make(seed=999, **settings)
    resumed.load_state_dict(torch.load(tmp_path / "pso.pt"))
    trajectory(resumed, neg_rastrigin, 30)
    assert_same_state(full, resumed)


def test_load_state_dict_validates():
    state = make(dim=3).state_dict()
    with pytest.raises(ValueError, match="dimension"):
        make(dim=4).load_state_dict(state)
    with pytest.raises(ValueError, match="n_particles"):
        make(dim=3, n_particles=7).load_state_dict(state)
    with pytest.raises(ValueError, match="bounds"):
        make(dim=3, half_width=1.0).load_state_dict(state)
    with pytest.raises(ValueError, match="rng_state"):
        make(dim=3).load_state_dict({k: v for k, v in state.items() if k != "rng_state"})


# ------------------------------------------------------------------------ inertia
def test_inertia_schedules():
    assert ConstantInertia(0.5)(0) == ConstantInertia(0.5)(1000) == 0.5
    linear = make_inertia("linear", w_start=0.9, w_end=0.4, n_iterations=100)
    assert [linear(t) for t in (0, 50, 100, 250)] == pytest.approx([0.9, 0.65, 0.4, 0.4])
    switch = make_inertia("switch", w_global=0.9, w_local=0.4)
    assert switch.switch_iteration == 160
    assert [switch(t) for t in (0, 159, 160, 500)] == [0.9, 0.9, 0.4, 0.4]
    assert isinstance(make_inertia("constant"), ConstantInertia)


# ------------------------------------------------------------------------- errors
@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        (dict(lower=[0.0, 1.0], upper=[1.0, 0.5]), r"lower\[1\].*dimension 1"),
        (dict(lower=[0.0, 0.0, 0.0], upper=[1.0, 1.0]), "lower and upper"),
        (dict(lower=[[0.0]], upper=[[1.0]]), "lower"),
        (dict(lower=[float("nan"), 0.0], upper=[1.0, 1.0]), "lower"),
        (dict(lower=[0.0], upper=[float("inf")]), "upper"),
        (dict(n_particles=1), "n_particles"),
        (dict(c1=-0.1), "c1"),
        (dict(c2=-0.1), "c2"),
        (dict(inertia=-0.1), "inertia"),
        (dict(inertia="switch"), "inertia"),
        (dict(vmax_fraction=0.0), "vmax_fraction"),
        (dict(vmax_fraction=float("inf")), "vmax_fraction"),
        (dict(bound_handling="wrap"), "bound_handling"),
    ],
)
def test_bad_settings_raise(kwargs, match):
    with pytest.raises(ValueError, match=match):
        ParticleSwarm(**kwargs)


@pytest.mark.parametrize(
    ("build", "match"),
    [
        (lambda: make_inertia("cosine"), "inertia schedule"),
        (lambda: make_inertia("switch", w_local=-1.0), "w_local"),
        (lambda: make_inertia("switch", switch_iteration=-1), "switch_iteration"),
        (lambda: make_inertia("linear", w_start=-1.0, n_iterations=10), "w_start"),
        (lambda: make_inertia("linear", n_iterations=0), "n_iterations"),
        (lambda: make(n_particles=4).tell(torch.zeros(5)), "fitness"),
    ],
)
def test_bad_schedule_and_fitness_raise(build, match):
    with pytest.raises(ValueError, match=match):
        build()


# --------------------------------------------------------------------------- NaN
def test_nan_fitness_is_never_a_best():
    pso = make(dim=2, n_particles=4, seed=0)
    pso.tell(torch.full((4,), float("nan")))
    assert pso.best_fitness == -math.inf and torch.isfinite(pso.best_position).all()
    assert (pso.swarm["fitness"] == -math.inf).all() and torch.isfinite(pso.ask()).all()

    x = pso.ask()
    pso.tell(torch.tensor([float("nan"), 1.0, float("nan"), 0.5], dtype=torch.float64))
    assert pso.best_fitness == 1.0 and torch.equal(pso.best_position, x[1])
    assert torch.equal(pso.swarm["best_fitness"], torch.tensor([-math.inf, 1.0, -math.inf, 0.5], dtype=torch.float64))

    pso.tell(torch.full((4,), float("nan")))
    assert pso.best_fitness == 1.0 and torch.equal(pso.best_position, x[1])


def test_reevaluate_best_averages_and_hands_over_the_global_best():
    pso = ParticleSwarm([0.0], [1.0], n_particles=3, seed=0)
    pso.reevaluate_best(torch.tensor([1.0]))          # nothing evaluated yet: no-op
    assert pso.best_particle() is None and pso.best_fitness.item() == -math.inf
    pso.tell(torch.tensor([1.0, 9.0, 4.0]))           # particle 1 had a lucky episode
    assert pso.best_particle() == 1 and pso.best_fitness.item() == 9.0
    lucky = pso.swarm["best_position"][1].clone()
    pso.reevaluate_best(torch.tensor([3.0, 3.0]))     # (9 + 3 + 3) / 3 = 5: still the best
    assert pso.best_fitness.item() == pytest.approx(5.0)
    assert pso.swarm["best_count"][1].item() == 3 and pso.best_evaluations == 3
    assert torch.equal(pso.best_position, lucky)
    pso.reevaluate_best(torch.tensor([1.0, float("nan")]))  # NaN counts as -inf: averaged down
    assert pso.best_particle() != 1
    assert torch.equal(pso.best_position, pso.swarm["best_position"][pso.best_particle()])
    assert pso.best_fitness.item() == pso.swarm["best_fitness"].max().item()


def test_reevaluated_swarm_resumes_exactly(tmp_path):
    def run(pso, n):
        for _ in range(n):
            x = pso.ask()
            if pso.best_particle() is not None:   # noisy re-evaluation of B_g, seeded by the iteration
                g = torch.Generator().manual_seed(pso.iteration)
                pso.reevaluate_best(neg_sphere(pso.best_position[None])
                                    + torch.randn(2, generator=g, dtype=torch.float64))
            pso.tell(neg_sphere(x))
    full = make(seed=3)
    run(full, 20)
    first = make(seed=3)
    run(first, 8)
    torch.save(first.state_dict(), tmp_path / "pso.pt")
    resumed = make(seed=3)
    resumed.load_state_dict(torch.load(tmp_path / "pso.pt"))
    run(resumed, 12)
    assert_same_state(full, resumed)
    assert int(full.swarm["best_count"].max()) > 1
