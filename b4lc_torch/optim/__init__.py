"""Optimisers for the motor-pattern parameters (paper Section III)."""

from b4lc_torch.optim.pso import (
    BOUND_RULES,
    INERTIA_SCHEDULES,
    PAPER_BOUNDS,
    BoxBounds,
    ConstantInertia,
    InertiaSchedule,
    LinearInertia,
    ParticleSwarm,
    SwitchInertia,
    clamp_to_box,
    make_inertia,
    reflect_into_box,
)

__all__ = [
    "BOUND_RULES",
    "INERTIA_SCHEDULES",
    "PAPER_BOUNDS",
    "BoxBounds",
    "ConstantInertia",
    "InertiaSchedule",
    "LinearInertia",
    "ParticleSwarm",
    "SwitchInertia",
    "clamp_to_box",
    "make_inertia",
    "reflect_into_box",
]
