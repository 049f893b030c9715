"""The PSO fitness of a motor-pattern parameter set, Eqs. (5)-(9) of the paper (Sec. III-C), per
robot of a rollout (:mod:`b4lc_torch.metrics.episode` conventions: valid rows, 25 ms samples).
"""
from __future__ import annotations

import torch
from tensordict import TensorDict, TensorDictBase

from b4lc_torch.metrics.episode import (_masked_sum, cyclic_walking, delta_xcom, episode_mask, fell, forward_speed,
                                        lock_hip_torque, sagittal_torque, sample_mask, walking_steps)
from suites.biped import V_REF

__all__ = ["fitness_terms", "fitness"]


def fitness_terms(td: TensorDictBase, v_ref: float = V_REF, dt: float | None = None) -> TensorDict:
    """The fitness terms of Eqs. (6)-(9), ``[B]`` each, in a TensorDict with ``walking_steps``,
    ``fell``, ``n_samples`` (valid 25 ms samples) and ``n_cyclic`` (those in cyclic walking).

    * ``f1 = s_w`` (Eq. 6): :func:`~b4lc_torch.metrics.episode.walking_steps`.
    * ``f2 = Σ_i |ΔXcom_i| / s_w`` (Eq. 7): sum over all valid 25 ms samples (standing and walking
      initiation included); the denominator is ``max(s_w, 1)`` so a robot that never steps gets
      its plain accumulated deviation instead of a division by zero.
    * ``f3 = Σ_i (V_ref - V_i)^2 / i_t`` (Eq. 8): over the valid 25 ms samples *in cyclic walking
      mode*, ``i_t`` their number. The robot starts by standing still and shifting its weight
      (~1 s at ~0 m/s, by design and the same for every particle); counting those samples would add
      a near-constant ``V_ref^2`` penalty diluted by the episode length, mixing f3 with f1, and
      PSO only changes LP and AHS, which act in cyclic walking. No cyclic-walking sample:
      ``f3 = V_ref^2`` (the deviation of a robot that does not walk).
    * ``f4 = Σ_i τ^h_i / i_t`` (Eq. 9): mean over *all* valid control steps of the Lock Hip
      braking torque ``|τ_LH,left| + |τ_LH,right|`` (N m). Lock Hip fires in short bursts at the
      end of the swing, so every control step is used rather than the 25 ms grid.
    * ``f5`` (not in the paper; weight ``k5`` of :func:`fitness`, 0 by default):
      ``Σ_i τ^s_i / s_w``, the :func:`~b4lc_torch.metrics.episode.sagittal_torque` (N m)
      accumulated over the valid 25 ms samples per walking step, i.e. Table I's two torque
      columns (accumulated per cycle = two steps) as one effort term. In this controller Lock
      Hip is a PD reflex whose torque (f4) hardly depends on the motor patterns, so f4 alone
      does not make PSO prefer less torque; per step rather than per second, so a slower
      cadence does not look cheaper.
    * ``f6`` (not in the paper; weight ``k6``, 0 by default): ``(V_ref - mean_i V_i)^2`` over
      f3's samples, the squared error of the mean speed that Table I's velocity deviation
      measures. f3 is mostly the speed's swing within each step (≈ 0.04 (m/s)^2 on a walk, of
      which a 0.04 m/s slower mean adds 0.0016), so f3 alone hardly tells the swarm the mean
      speed is off. No cyclic-walking sample: ``V_ref^2``.
    """
    mask = episode_mask(td)
    samples = sample_mask(td, dt=dt)
    s_w = walking_steps(td)
    f2 = _masked_sum(delta_xcom(td).abs(), samples) / s_w.clamp_min(1.0)
    cyc = samples & cyclic_walking(td)
    speed = forward_speed(td)
    n_cyc = cyc.sum(1)
    walked = n_cyc > 0
    not_walked = torch.full_like(s_w, float(v_ref) ** 2)  # f3 and f6 of a robot that never walks
    f3 = torch.where(walked, _masked_sum((v_ref - speed) ** 2, cyc) / n_cyc.clamp_min(1), not_walked)
    f6 = torch.where(walked, (v_ref - _masked_sum(speed, cyc) / n_cyc.clamp_min(1)) ** 2, not_walked)
    f4 = _masked_sum(lock_hip_torque(td), mask) / mask.sum(1).clamp_min(1)
    f5 = _masked_sum(sagittal_torque(td), samples) / s_w.clamp_min(1.0)
    return TensorDict({"f1": s_w.clone(), "f2": f2, "f3": f3.to(s_w.dtype), "f4": f4.to(s_w.dtype),
                       "f5": f5.to(s_w.dtype), "f6": f6.to(s_w.dtype),
                       "walking_steps": s_w, "fell": fell(td), "n_samples": samples.sum(1),
                       "n_cyclic": n_cyc}, batch_size=s_w.shape)


def fitness(td: TensorDictBase, k1: float = 1.0, k2: float = 1.0, k3: float = 1.0, k4: float = 1.0,
            k5: float = 0.0, k6: float = 0.0, v_ref: float = V_REF, dt: float | None = None) -> TensorDict:
    """Eq. (5), ``F = k1 f1 - k2 f2 - k3 f3 - k4 f4`` per robot (higher is better), ``- k5 f5``
    when the effort term is on (``k5`` > 0) and ``- k6 f6`` when the mean-speed term is
    (``k6`` > 0): the :func:`fitness_terms` TensorDict ``[B]`` plus ``"fitness"``."""
    out = fitness_terms(td, v_ref=v_ref, dt=dt)
    out.set("fitness", k1 * out["f1"] - k2 * out["f2"] - k3 * out["f3"] - k4 * out["f4"]
            - k5 * out["f5"] - k6 * out["f6"])
    return out
