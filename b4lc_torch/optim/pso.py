"""Generic, robot-agnostic Particle Swarm Optimiser (paper Section III-B/C).

The searcher follows an ask/tell protocol and knows nothing about the robot:
``ask()`` returns the particle positions to evaluate and ``tell(fitness)``
updates the personal/global bests and moves the swarm with Eq. (2) and (3).

Conventions
-----------
* Fitness is **maximised** (the paper's fitness (5) is maximised). A NaN
  fitness is treated as ``-inf``: it never becomes a personal or global best.
* Everything is kept in ``torch.float64`` on the CPU: the swarm is tiny, so
  the cost is negligible, and double precision keeps fitness comparisons and
  the reflection arithmetic free of rounding drift. Cast ``ask()`` as needed.
* The update made by a ``tell`` call uses ``omega = inertia(t)`` where ``t``
  is :attr:`ParticleSwarm.iteration` before the call (0 for the first one).
* Velocities are clamped per dimension to ``|v_d| <= vmax_fraction *
  (upper_d - lower_d)`` (pagmo-style normalised maximum velocity) after
  Eq. (2); initial velocities are uniform in ``[-vmax, vmax)``, initial
  positions uniform in the box.
* Bound handling after Eq. (3), chosen by name (see :data:`BOUND_RULES`):
  ``"clamp"`` projects onto the box and zeroes the offending velocity
  components; ``"reflect"`` mirrors the position back inside (any number of
  times, so it holds for arbitrarily large steps) and inverts the velocity
  component when the number of reflections is odd.
* Noisy fitness: :meth:`ParticleSwarm.reevaluate_best` averages further evaluations of the
  global best B_g into its fitness (a personal best then holds the mean of all its
  evaluations, ``best_count`` of them). A lucky single evaluation is averaged down and loses
  B_g to a better-verified particle, so the best-so-far fitness may decrease.
* All randomness comes from one ``torch.Generator`` seeded from ``seed``; the
  same seed gives a bit-identical trajectory, and :meth:`state_dict` /
  :meth:`load_state_dict` resume it exactly.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple, Protocol

import torch
from tensordict import TensorDict
from torch import Tensor

DTYPE = torch.float64


class BoxBounds(NamedTuple):
    """Named box bounds of a search space."""

    names: tuple[str, ...]
    lower: tuple[float, ...]
    upper: tuple[float, ...]


#: Eq. (4): search space of the LP (ankle) and AHS (hip) motor-pattern parameters.
PAPER_BOUNDS = BoxBounds(
    names=("T_a1", "T_a2", "A_a", "T_h1", "T_h2", "A_h"),
    lower=(0.0, 0.6, 0.0, 0.0, 0.4, 0.0),
    upper=(0.6, 0.9, 1.0, 0.4, 0.7, 1.0),
)


# --------------------------------------------------------------------------- inertia
class InertiaSchedule(Protocol):
    """Inertia weight omega of Eq. (2) as a function of the iteration index."""

    def __call__(self, iteration: int) -> float: ...


def _check_weight(key: str, value: float) -> None:
    if not math.isfinite(value) or value < 0:
        raise ValueError(f"inertia {key} must be a finite number >= 0, got {value!r}")


@dataclass(frozen=True)
class ConstantInertia:
    """omega = w at every iteration."""

    w: float = 0.7298

    def __post_init__(self) -> None:
        _check_weight("w", self.w)

    def __call__(self, iteration: int) -> float:
        return self.w


@dataclass(frozen=True)
class LinearInertia:
    """omega goes linearly from ``w_start`` (t=0) to ``w_end`` (t=n_iterations), then stays."""

    n_iterations: int
    w_start: float = 0.9
    w_end: float = 0.4

    def __post_init__(self) -> None:
        _check_weight("w_start", self.w_start)
        _check_weight("w_end", self.w_end)
        if self.n_iterations < 1:
            raise ValueError(f"inertia n_iterations must be >= 1, got {self.n_iterations!r}")

    def __call__(self, iteration: int) -> float:
        frac = min(iteration, self.n_iterations) / self.n_iterations
        return self.w_start + (self.w_end - self.w_start) * frac


@dataclass(frozen=True)
class SwitchInertia:
    """Paper Section IV-A: global search (``w_global``) before ``switch_iteration``
    (160 in the paper), local search (``w_local``) from then on.

    The paper gives no numeric weights; the defaults are the usual 0.9 / 0.4.
    """

    w_global: float = 0.9
    w_local: float = 0.4
    switch_iteration: int = 160

    def __post_init__(self) -> None:
        _check_weight("w_global", self.w_global)
        _check_weight("w_local", self.w_local)
        if self.switch_iteration < 0:
            raise ValueError(f"inertia switch_iteration must be >= 0, got {self.switch_iteration!r}")

    def __call__(self, iteration: int) -> float:
        return self.w_global if iteration < self.switch_iteration else self.w_local


INERTIA_SCHEDULES: dict[str, Callable[..., InertiaSchedule]] = {
    "constant": ConstantInertia,
    "linear": LinearInertia,
    "switch": SwitchInertia,
}


def make_inertia(name: str, **params: Any) -> InertiaSchedule:
    """Build the inertia schedule registered as ``name`` (see :data:`INERTIA_SCHEDULES`)."""
    if name not in INERTIA_SCHEDULES:
        raise ValueError(f"unknown inertia schedule {name!r}; choose one of {sorted(INERTIA_SCHEDULES)}")
    return INERTIA_SCHEDULES[name](**params)


# ---------------------------------------------------------------------- bound rules
def clamp_to_box(x: Tensor, v: Tensor, lower: Tensor, upper: Tensor) -> tuple[Tensor, Tensor]:
    """Project ``x`` onto the box and zero the velocity components that were clamped."""
    inside = torch.clamp(x, lower, upper)
    return inside, torch.where(inside == x, v, 0.0)


def reflect_into_box(x: Tensor, v: Tensor, lower: Tensor, upper: Tensor) -> tuple[Tensor, Tensor]:
    """Mirror ``x`` back into the box (repeatedly, via a period-``2 * width`` fold)
    and invert the velocity components that underwent an odd number of reflections.

    The final clamp only absorbs floating-point rounding at the walls.
    """
    width = upper - lower
    folded = torch.remainder(x - lower, 2 * width)
    mirrored = folded > width
    inside = lower + torch.where(mirrored, 2 * width - folded, folded)
    return torch.clamp(inside, lower, upper), torch.where(mirrored, -v, v)


BOUND_RULES: dict[str, Callable[[Tensor, Tensor, Tensor, Tensor], tuple[Tensor, Tensor]]] = {
    "clamp": clamp_to_box,
    "reflect": reflect_into_box,
}


# -------------------------------------------------------------------------- searcher
def _as_bounds(lower: Sequence[float] | Tensor, upper: Sequence[float] | Tensor) -> tuple[Tensor, Tensor]:
    lo = torch.as_tensor(lower, dtype=DTYPE, device="cpu").clone()
    hi = torch.as_tensor(upper, dtype=DTYPE, device="cpu").clone()
    for key, bound in (("lower", lo), ("upper", hi)):
        if bound.ndim != 1 or bound.numel() == 0:
            raise ValueError(f"{key} must be a non-empty 1-D tensor, got shape {tuple(bound.shape)}")
        if not torch.isfinite(bound).all():
            raise ValueError(f"{key} must be finite, got {bound.tolist()}")
    if lo.shape != hi.shape:
        raise ValueError(f"lower and upper must have the same shape, got {tuple(lo.shape)} and {tuple(hi.shape)}")
    bad = torch.nonzero(lo >= hi).flatten()
    if bad.numel():
        d = int(bad[0])
        raise ValueError(f"lower[{d}]={lo[d].item()} must be < upper[{d}]={hi[d].item()} (dimension {d})")
    return lo, hi


class ParticleSwarm:
    """Global-best PSO with the paper's updates, Eq. (2) and (3), maximising fitness.

    Args:
        lower, upper: box bounds, one value per dimension (default: Eq. (4),
            :data:`PAPER_BOUNDS`).
        n_particles: swarm size (>= 2).
        c1, c2: acceleration constants of Eq. (2) (>= 0).
        inertia: omega of Eq. (2): a number (constant) or an :class:`InertiaSchedule`
            (see :func:`make_inertia`).
        bound_handling: name of a rule in :data:`BOUND_RULES`.
        vmax_fraction: maximum speed per dimension as a fraction of the box width (> 0).
        seed: seed of the optimiser's own ``torch.Generator``.
    """

    def __init__(
        self,
        lower: Sequence[float] | Tensor = PAPER_BOUNDS.lower,
        upper: Sequence[float] | Tensor = PAPER_BOUNDS.upper,
        *,
        n_particles: int = 20,
        c1: float = 1.49445,
        c2: float = 1.49445,
        inertia: InertiaSchedule | float = 0.7298,
        bound_handling: str = "reflect",
        vmax_fraction: float = 0.5,
        seed: int = 0,
    ) -> None:
        self._lower, self._upper = _as_bounds(lower, upper)
        if not isinstance(n_particles, int) or n_particles < 2:
            raise ValueError(f"n_particles must be an int >= 2, got {n_particles!r}")
        for key, c in (("c1", c1), ("c2", c2)):
            if not math.isfinite(c) or c < 0:
                raise ValueError(f"{key} must be a finite number >= 0, got {c!r}")
        if isinstance(inertia, (int, float)):
            inertia = ConstantInertia(float(inertia))
        elif not callable(inertia):
            raise ValueError(f"inertia must be a number or an InertiaSchedule (see make_inertia), got {inertia!r}")
        if bound_handling not in BOUND_RULES:
            raise ValueError(f"unknown bound_handling {bound_handling!r}; choose one of {sorted(BOUND_RULES)}")
        if not math.isfinite(vmax_fraction) or vmax_fraction <= 0:
            raise ValueError(f"vmax_fraction must be a finite number > 0, got {vmax_fraction!r}")

        self._c1, self._c2, self._inertia = float(c1), float(c2), inertia
        self._bound_rule = BOUND_RULES[bound_handling]
        self._vmax = vmax_fraction * (self._upper - self._lower)
        self._generator = torch.Generator().manual_seed(seed)
        self._iteration = 0

        shape = (n_particles, self.dim)
        width = self._upper - self._lower
        position = self._lower + width * torch.rand(shape, generator=self._generator, dtype=DTYPE)
        velocity = self._vmax * (2 * torch.rand(shape, generator=self._generator, dtype=DTYPE) - 1)
        unevaluated = torch.full((n_particles,), -math.inf, dtype=DTYPE)
        self._swarm = TensorDict(
            {
                "position": position,
                "velocity": velocity,
                "best_position": position.clone(),
                "best_fitness": unevaluated.clone(),
                "best_count": torch.zeros(n_particles, dtype=DTYPE),
                "fitness": unevaluated,
            },
            batch_size=[n_particles],
        )
        self._global_best_position = position[0].clone()
        self._global_best_fitness = torch.tensor(-math.inf, dtype=DTYPE)

    # ------------------------------------------------------------------ properties
    @property
    def dim(self) -> int:
        return self._lower.numel()

    @property
    def n_particles(self) -> int:
        return self._swarm.batch_size[0]

    @property
    def iteration(self) -> int:
        """Number of completed ``tell`` calls."""
        return self._iteration

    @property
    def best_position(self) -> Tensor:
        """Global best position B_g (copy)."""
        return self._global_best_position.clone()

    @property
    def best_fitness(self) -> Tensor:
        """Fitness of B_g as a 0-d tensor (``-inf`` before any finite evaluation)."""
        return self._global_best_fitness.clone()

    @property
    def best_evaluations(self) -> int:
        """Evaluations averaged into B_g's fitness (0 before any finite evaluation)."""
        k = self.best_particle()
        return 0 if k is None else int(self._swarm["best_count"][k])

    @property
    def swarm(self) -> TensorDict:
        """Copy of the swarm state (batch_size ``[n_particles]``)."""
        return self._swarm.clone()

    # -------------------------------------------------------------------- ask/tell
    def ask(self) -> Tensor:
        """Positions to evaluate, shape ``[n_particles, dim]`` (float64 copy)."""
        return self._swarm["position"].clone()

    def tell(self, fitness: Tensor) -> None:
        """Record the fitness of the last ``ask()`` positions, update B_p and B_g,
        then move the swarm with Eq. (2) and (3). NaN fitness counts as ``-inf``."""
        f = torch.as_tensor(fitness, dtype=DTYPE, device="cpu")
        if f.shape != (self.n_particles,):
            raise ValueError(f"fitness must have shape ({self.n_particles},), got {tuple(f.shape)}")
        f = torch.where(torch.isnan(f), -math.inf, f)

        s = self._swarm
        improved = f > s["best_fitness"]
        s["best_fitness"] = torch.where(improved, f, s["best_fitness"])
        s["best_position"] = torch.where(improved[:, None], s["position"], s["best_position"])
        s["best_count"] = torch.where(improved, torch.ones_like(f), s["best_count"])
        s["fitness"] = f
        k = int(torch.argmax(s["best_fitness"]))
        if s["best_fitness"][k] > self._global_best_fitness:
            self._global_best_fitness = s["best_fitness"][k].clone()
            self._global_best_position = s["best_position"][k].clone()

        self._move()
        self._iteration += 1

    def best_particle(self) -> int | None:
        """Index of the particle whose personal best is B_g (``None`` before any finite fitness)."""
        if not torch.isfinite(self._global_best_fitness):
            return None
        return int(torch.argmax(self._swarm["best_fitness"]))

    def reevaluate_best(self, fitness: Tensor) -> None:
        """Average new evaluations ``fitness`` [R] of B_g (the personal best of
        :meth:`best_particle`) into its fitness, then make B_g the best personal best again.
        Call it between an ``ask()`` and its ``tell()``; it uses no randomness."""
        k = self.best_particle()
        f = torch.as_tensor(fitness, dtype=DTYPE, device="cpu").reshape(-1)
        if k is None or f.numel() == 0:
            return
        f = torch.where(torch.isnan(f), -math.inf, f)
        s = self._swarm
        n = s["best_count"][k]
        s["best_fitness"][k] = (s["best_fitness"][k] * n + f.sum()) / (n + f.numel())
        s["best_count"][k] = n + f.numel()
        j = int(torch.argmax(s["best_fitness"]))
        self._global_best_fitness = s["best_fitness"][j].clone()
        self._global_best_position = s["best_position"][j].clone()

    def _move(self) -> None:
        """Eq. (2) with Rand1/Rand2 drawn per particle and per dimension in [0, 1),
        velocity clamping to ``vmax``, then Eq. (3) followed by the bound rule."""
        s, g = self._swarm, self._generator
        x, v = s["position"], s["velocity"]
        r1 = torch.rand(x.shape, generator=g, dtype=DTYPE)
        r2 = torch.rand(x.shape, generator=g, dtype=DTYPE)
        omega = self._inertia(self._iteration)
        v = omega * v + self._c1 * r1 * (s["best_position"] - x) + self._c2 * r2 * (self._global_best_position - x)
        v = torch.clamp(v, -self._vmax, self._vmax)
        s["position"], s["velocity"] = self._bound_rule(x + v, v, self._lower, self._upper)

    def run(self, fn: Callable[[Tensor], Tensor], n_iterations: int) -> tuple[Tensor, Tensor]:
        """Ask, evaluate ``fn`` (positions -> fitness) and tell, ``n_iterations`` times;
        return ``(best_position, best_fitness)``."""
        for _ in range(n_iterations):
            self.tell(fn(self.ask()))
        return self.best_position, self.best_fitness

    # --------------------------------------------------------------- checkpointing
    def state_dict(self) -> dict[str, Any]:
        """Tensors and plain Python values only (loadable with ``weights_only=True``).

        Hyper-parameters (c1, c2, inertia, bound rule, vmax) are not stored:
        build the resuming optimiser with the same settings.
        """
        return {
            "swarm": {key: value.clone() for key, value in self._swarm.items()},
            "global_best_position": self._global_best_position.clone(),
            "global_best_fitness": self._global_best_fitness.clone(),
            "iteration": self._iteration,
            "rng_state": self._generator.get_state(),
            "lower": self._lower.clone(),
            "upper": self._upper.clone(),
        }

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        """Restore a :meth:`state_dict` exactly, after checking it fits this optimiser."""
        missing = {"swarm", "global_best_position", "global_best_fitness", "iteration", "rng_state", "lower", "upper"}
        missing -= state.keys()
        if missing:
            raise ValueError(f"state_dict is missing keys {sorted(missing)}")
        lower = torch.as_tensor(state["lower"], dtype=DTYPE)
        upper = torch.as_tensor(state["upper"], dtype=DTYPE)
        if lower.shape != self._lower.shape:
            raise ValueError(f"state_dict dimension mismatch: state has dim {lower.numel()}, optimiser has dim {self.dim}")
        if not (torch.equal(lower, self._lower) and torch.equal(upper, self._upper)):
            raise ValueError("state_dict lower/upper bounds differ from this optimiser's bounds")
        n, d = self.n_particles, self.dim
        shapes = {"position": (n, d), "velocity": (n, d), "best_position": (n, d), "best_fitness": (n,),
                  "best_count": (n,), "fitness": (n,)}
        swarm = dict(state["swarm"])
        if "best_count" not in swarm:  # checkpoints from before re-evaluation: one evaluation each
            swarm["best_count"] = torch.isfinite(torch.as_tensor(swarm["best_fitness"])).to(DTYPE)
        for key, shape in shapes.items():
            got = tuple(swarm[key].shape) if key in swarm else None
            if got != shape:
                raise ValueError(f"state_dict swarm[{key!r}] has shape {got}, expected {shape} (n_particles={n}, dim={d})")
        if tuple(state["global_best_position"].shape) != (d,):
            raise ValueError(f"state_dict global_best_position must have shape ({d},)")

        self._swarm = TensorDict({k: swarm[k].to(DTYPE).clone() for k in shapes}, batch_size=[n])
        self._global_best_position = state["global_best_position"].to(DTYPE).clone()
        self._global_best_fitness = torch.as_tensor(state["global_best_fitness"], dtype=DTYPE).clone()
        self._iteration = int(state["iteration"])
        self._generator.set_state(state["rng_state"])
