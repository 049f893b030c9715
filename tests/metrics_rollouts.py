"""Hand-built rollout tensordicts with every key the metrics (:mod:`b4lc_torch.metrics`) read."""
import torch
from tensordict import TensorDict

from b4lc_torch.control.modes import CYCLIC_WALKING
from b4lc_torch.control.phases import LEG_SWING, STABILIZATION, WEIGHT_ACCEPTANCE


def make_td(B=2, T=60, dt=0.005):
    """A synthetic rollout with every key the metrics read: zeros, cyclic walking, no done."""
    t = torch.arange(T, dtype=torch.float32)[None, :, None].expand(B, T, 1)
    z = lambda *s, dtype=torch.float32: torch.zeros(B, T, *s, dtype=dtype)  # noqa: E731
    return TensorDict({
        "time": t * dt, "step_count": z(1), "com_vel": z(3), "action": z(21),
        ("b4lc", "delta_xcom"): z(1), ("b4lc", "lock_hip_torque"): z(2),
        ("b4lc", "phase"): z(2, dtype=torch.int64),
        ("next", "time"): (t + 1) * dt, ("next", "step_count"): z(1),
        ("next", "b4lc", "phase"): z(2, dtype=torch.int64),
        ("next", "b4lc", "mode"): torch.full((B, T, 1), CYCLIC_WALKING, dtype=torch.int64),
        ("next", "done"): z(1, dtype=torch.bool), ("next", "terminated"): z(1, dtype=torch.bool),
        ("next", "truncated"): z(1, dtype=torch.bool),
    }, batch_size=[B, T])


def set_heel_strikes(td, b, leg, rows):
    """Leg ``leg`` of robot ``b`` swings, and switches to weight acceptance at each of ``rows``."""
    T = td.batch_size[1]
    nxt = torch.full((T,), LEG_SWING, dtype=torch.int64)
    for r in rows:
        nxt[r:r + 3] = WEIGHT_ACCEPTANCE
        nxt[r + 3:r + 6] = STABILIZATION
    prev = torch.cat([nxt.new_tensor([LEG_SWING]), nxt[:-1]])
    td["next", "b4lc", "phase"][b, :, leg] = nxt
    td["b4lc", "phase"][b, :, leg] = prev


def end_at(td, b, row, terminated=True):
    td["next", "done"][b, row] = True
    td["next", "terminated" if terminated else "truncated"][b, row] = True
