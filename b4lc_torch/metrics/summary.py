"""The per-episode metrics of a rollout and their means over the episodes: walking steps and falls,
mean speed, Table I, the gait report and how the falls ended, as JSON-ready rows (``None`` for
NaN). Text: :func:`b4lc_torch.reports.format_table`.
"""
from __future__ import annotations

import functools

import torch
from tensordict import TensorDict, TensorDictBase

from b4lc_torch.metrics.episode import end_peak_speed, end_swing_contact, fell, mean_speed, walking_steps
from b4lc_torch.metrics.gait import GAIT_KEYS, contact_time, gait_report, walk_violation
from b4lc_torch.metrics.table1 import _value, table1
from suites.biped import V_REF

__all__ = ["EPISODE_KEYS", "SUMMARY_KEYS", "FALL_KEYS", "actuator_limits", "body_weight", "summarise",
           "episode_metrics", "summarise_metrics", "episode_walk_violations"]

#: Summary means over the episodes that fell only: how they fell (:func:`~b4lc_torch.metrics.episode.end_peak_speed`).
FALL_KEYS = ("end_peak_speed", "end_swing_contact")
EPISODE_KEYS = ("seed", "steps", "fell", "mean_speed", "velocity_deviation_pct",
                "ankle_torque_per_cycle", "hip_torque_per_cycle", "xcom_deviation_per_cycle",
                "contact_time", "end_peak_speed", "end_swing_contact") + GAIT_KEYS
SUMMARY_KEYS = ("success_rate", "mean_speed", "velocity_deviation_pct", "ankle_torque_per_cycle",
                "hip_torque_per_cycle", "xcom_deviation_per_cycle", "contact_time") + GAIT_KEYS


@functools.lru_cache(maxsize=1)
def actuator_limits() -> tuple[torch.Tensor, torch.Tensor]:
    """``(low, high)`` [21] torque limits of the biped's actuators (``actuator_ctrlrange``, what
    the env's action spec and MuJoCo's clipping use)."""
    import mujoco

    from suites import biped

    model = mujoco.MjModel.from_xml_string(*biped.get_model_and_assets())
    r = torch.as_tensor(model.actuator_ctrlrange, dtype=torch.float32)
    return r[:, 0].clone(), r[:, 1].clone()


@functools.lru_cache(maxsize=1)
def body_weight() -> float:
    """The biped's weight (N): total mass of ``biped.xml`` times g (the gait report's BW)."""
    import mujoco

    from suites import biped
    from suites.readings import GRAVITY

    model = mujoco.MjModel.from_xml_string(*biped.get_model_and_assets())
    return float(model.body_subtreemass[0]) * GRAVITY


def _nanmean(values: list[float | None]) -> float | None:
    finite = [v for v in values if v is not None]
    return sum(finite) / len(finite) if finite else None


def summarise(td: TensorDictBase, seed: int = 0, steps: int = 30, v_ref: float = V_REF,
              limits=None) -> dict:
    """Per-episode metrics and their means over episodes (JSON-ready; ``None`` for NaN).

    Per episode i: ``seed`` (``seed + i``), ``steps`` (s_w), ``fell``, ``mean_speed`` (forward
    CoM speed over walking steps 5-30, :func:`~b4lc_torch.metrics.episode.mean_speed`), ``velocity_deviation_pct``
    (first 10 s of cyclic walking) and the per-cycle ``ankle_torque_per_cycle``,
    ``hip_torque_per_cycle`` (N m, torques clipped to ``limits``, default the actuator limits)
    and ``xcom_deviation_per_cycle`` (m) of Table I, and ``flight_fraction`` (share of cyclic
    walking with no foot on the ground, :func:`~b4lc_torch.metrics.gait.flight_fraction`) and ``contact_time``
    (ground contact per step in cyclic walking, s, :func:`~b4lc_torch.metrics.gait.contact_time`), and how the
    episode ended: ``end_peak_speed`` (m/s, highest CoM speed in its last second) and
    ``end_swing_contact`` (s a swing foot bore weight in its last 0.8 s). Summary:
    ``success_rate`` (fraction with ``steps`` walking steps and no fall), the NaN-skipping
    mean of each metric of :data:`SUMMARY_KEYS`, ``falls`` and the means of :data:`FALL_KEYS`
    over the falls (``fall_end_peak_speed``, ``fall_end_swing_contact``; None without falls).
    """
    return summarise_metrics(episode_metrics(td, steps=steps, v_ref=v_ref, limits=limits), seed=seed,
                             steps=steps)


def episode_metrics(td: TensorDictBase, steps: int = 30, v_ref: float = V_REF, limits=None) -> TensorDict:
    """The per-episode metrics of :func:`summarise` as a ``[B]`` TensorDict (``steps``: s_w,
    ``fell``, then the metric keys of :data:`EPISODE_KEYS`): each robot's own, so a batch split
    into shares (:class:`~b4lc_torch.evaluation.EpisodeProblem`) gives the same rows as the whole batch."""
    limits = actuator_limits() if limits is None else limits
    t1 = table1(td, v_ref=v_ref, limits=limits)
    gait = gait_report(td, body_weight())
    metrics = {"steps": walking_steps(td), "fell": fell(td),
               "mean_speed": mean_speed(td, first_step=5, last_step=steps),
               **{k: t1[k] for k in ("velocity_deviation_pct", "ankle_torque_per_cycle",
                                     "hip_torque_per_cycle", "xcom_deviation_per_cycle")},
               "contact_time": contact_time(td),
               "end_peak_speed": end_peak_speed(td), "end_swing_contact": end_swing_contact(td),
               **{k: gait[k] for k in GAIT_KEYS}}
    return TensorDict(metrics, batch_size=[td.batch_size[0]])


def summarise_metrics(metrics: TensorDictBase, seed: int = 0, steps: int = 30) -> dict:
    """:func:`summarise` of the :func:`episode_metrics` of a batch seeded ``seed``."""
    s_w, fell = metrics["steps"], metrics["fell"]
    success = (s_w >= steps) & ~fell
    episodes = []
    for i in range(metrics.batch_size[0]):
        episodes.append({"seed": int(seed) + i, "steps": int(s_w[i]), "fell": bool(fell[i]),
                         **{k: _value(metrics[k][i]) for k in EPISODE_KEYS[3:]}})
    summary = {"success_rate": float(success.float().mean())}
    for k in SUMMARY_KEYS[1:]:
        summary[k] = _nanmean([e[k] for e in episodes])
    falls = [e for e in episodes if e["fell"]]
    summary["falls"] = len(falls)
    for k in FALL_KEYS:
        summary["fall_" + k] = _nanmean([e[k] for e in falls])  # None without falls
    return {"episodes": episodes, "summary": summary}


def episode_walk_violations(td: TensorDictBase, steps: int = 30, v_ref: float = V_REF) -> torch.Tensor:
    """:func:`~b4lc_torch.metrics.gait.walk_violation` of each episode of a rollout ``[B]``
    (float64), for a gait term in a fitness (``tune_reflexes.py --gait-weight``, the PSO's
    ``trainer.k7``)."""
    episodes = summarise(td, steps=steps, v_ref=v_ref)["episodes"]
    return torch.tensor([walk_violation(e) for e in episodes], dtype=torch.float64)
