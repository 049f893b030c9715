"""The EM-RL episode return of the CFV reflex (Sec. IV-C): the instant reward of Eq. (14),
``r(t) = exp(-k |ΔXcom_t|)`` every 25 ms, and the return of Eq. (11), ``R(e) = Σ_t r(t)``, on
plain tensors (:func:`reward_from_xcom`, :func:`episode_return`) and on a rollout
(:func:`xcom_rewards`, :func:`xcom_return`; :mod:`b4lc_torch.metrics.episode` conventions).
The update of Eqs. (12)-(13) that weighs episodes by ``R`` is :class:`~b4lc_torch.objectives.EMRLLoss`.
"""
from __future__ import annotations

import torch
from tensordict import TensorDictBase

from b4lc_torch.metrics.episode import control_dt, delta_xcom, episode_mask, sample_stride, walking_steps

__all__ = ["reward_from_xcom", "episode_return", "xcom_rewards", "xcom_return", "xcom_return_per_step"]


def reward_from_xcom(delta_xcom: torch.Tensor, k: float) -> torch.Tensor:
    """Instant reward of Eq. (14): ``r(t) = exp(-k * |dXcom_t|)``.

    ``delta_xcom`` is the deviation of the extrapolated centre of mass at each
    25 ms step; ``k > 0`` is the gain. The reward lies in ``(0, 1]`` (it is
    strictly positive for finite deviations), as EM-RL requires.
    """
    if not k > 0:
        raise ValueError(f"gain k must be > 0, got {k}.")
    return torch.exp(-k * delta_xcom.abs())


def episode_return(
    rewards: torch.Tensor, mask: torch.Tensor | None = None, dim: int = -1
) -> torch.Tensor:
    """Undiscounted episode return of Eq. (11): ``R(e) = sum_{t=1}^{t_e} r(t)``.

    Args:
        rewards: per-step rewards, time along ``dim`` (e.g. ``[K, T]``).
        mask: optional validity mask (``True`` for steps inside the episode,
            i.e. ``t <= t_e``), broadcast against ``rewards`` by appending
            trailing singleton dims; padded steps are ignored.
        dim: the time dimension.
    """
    if mask is not None:
        mask = mask.to(torch.bool)
        while mask.ndim < rewards.ndim:
            mask = mask.unsqueeze(-1)
        rewards = torch.where(mask, rewards, torch.zeros((), dtype=rewards.dtype, device=rewards.device))
    return rewards.sum(dim)


def xcom_rewards(td: TensorDictBase, k: float, dt: float | None = None) -> tuple[torch.Tensor, torch.Tensor]:
    """Eq. (14) at the 25 ms samples: ``(r [B, S], valid [B, S])`` with ``r = exp(-k |ΔXcom|)``
    (:func:`reward_from_xcom`) at rows ``0, k_s, 2 k_s, ...``
    (:func:`~b4lc_torch.metrics.episode.sample_stride`), ``valid`` marking samples inside the episode."""
    stride = sample_stride(control_dt(td) if dt is None else dt)
    r = reward_from_xcom(delta_xcom(td)[:, ::stride], k)
    return r, episode_mask(td)[:, ::stride]


def xcom_return(td: TensorDictBase, k: float, dt: float | None = None) -> torch.Tensor:
    """Eq. (11), ``R(e) = Σ_t r(t)`` ``[B]`` over the valid 25 ms samples
    (:func:`episode_return` of :func:`xcom_rewards`)."""
    r, valid = xcom_rewards(td, k, dt=dt)
    return episode_return(r, valid, dim=1)


def xcom_return_per_step(td: TensorDictBase, k: float, dt: float | None = None) -> torch.Tensor:
    """Eq. (11) counted per walking step rather than per 25 ms sample, beyond the paper: the mean
    reward ``r(t)`` over the valid samples times the episode's walking steps ``[B]``. The same
    30 steps earn the same return in a faster gait (Eq. (11)'s sum over time pays a slow one
    more), and a fall still loses the steps it did not walk. A fall before the first heel strike
    counts half a step: the return stays > 0, as Eq. (12)'s weighting by R needs, and below one
    step's."""
    r, valid = xcom_rewards(td, k, dt=dt)
    mean = episode_return(r, valid, dim=1) / valid.sum(1).clamp_min(1)
    return mean * walking_steps(td).to(mean.dtype).clamp_min(0.5)
