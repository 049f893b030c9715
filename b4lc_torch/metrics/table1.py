"""The metrics of the paper's Table I per robot of a rollout: torque accumulated at the sagittal
ankles and hips during one gait cycle, the velocity deviation during 10 s and ΔXcom accumulated
during one cycle (Sec. VI-B); and the comparison of two controllers on the same seeds, as the
table's before / after / improvement rows and as per-seed paired tests.

Gait cycles: :mod:`b4lc_torch.metrics.cycles`; samples and torques:
:mod:`b4lc_torch.metrics.episode`. Text and CSV: :mod:`b4lc_torch.reports`.
"""
from __future__ import annotations

import math

import torch
from tensordict import TensorDict, TensorDictBase

from b4lc_torch.metrics.cycles import cycle_bounds
from b4lc_torch.metrics.episode import (ANKLE_COLUMNS, HIP_COLUMNS, _masked_mean, control_dt, cyclic_walking,
                                        delta_xcom, episode_mask, forward_speed, joint_torques, sample_mask)
from suites.biped import V_REF

__all__ = ["TABLE1_KEYS", "per_cycle_sum", "ankle_torque_per_cycle", "hip_torque_per_cycle",
           "xcom_deviation_per_cycle", "velocity_deviation_pct", "table1", "table1_comparison",
           "paired_comparison"]

TABLE1_KEYS = ("ankle_torque_per_cycle", "hip_torque_per_cycle", "velocity_deviation_pct",
               "xcom_deviation_per_cycle")


def per_cycle_sum(td: TensorDictBase, signal: torch.Tensor, sampled: bool = True,
                  dt: float | None = None) -> torch.Tensor:
    """``[B]`` mean over the complete gait cycles (both legs pooled) of ``Σ signal`` over the rows
    of the cycle (only the 25 ms sample rows if ``sampled``); ``NaN`` without a complete cycle."""
    keep = sample_mask(td, dt=dt) if sampled else episode_mask(td)
    x = torch.where(keep, signal, torch.zeros((), dtype=signal.dtype, device=signal.device))
    csum = torch.cat([torch.zeros_like(x[:, :1]), x.cumsum(1)], 1)  # csum[:, t] = Σ_{u<t} x[:, u]
    out = torch.full((x.shape[0],), float("nan"), dtype=x.dtype)
    for b, cycles in enumerate(cycle_bounds(td)):
        if cycles:
            out[b] = torch.stack([csum[b, e] - csum[b, s] for s, e, _ in cycles]).mean()
    return out


def ankle_torque_per_cycle(td: TensorDictBase, limits=None, dt: float | None = None) -> torch.Tensor:
    """Table I "accumulated ankle torque during one cycle" (N m) ``[B]``: per gait cycle,
    ``Σ_samples (|τ_ankle_y,left| + |τ_ankle_y,right|)`` at the 25 ms samples, averaged over the
    complete cycles."""
    tau = joint_torques(td, ANKLE_COLUMNS, limits).abs().sum(-1)
    return per_cycle_sum(td, tau, dt=dt)


def hip_torque_per_cycle(td: TensorDictBase, limits=None, dt: float | None = None) -> torch.Tensor:
    """Table I "accumulated hip torque during one cycle" (N m) ``[B]``: as
    :func:`ankle_torque_per_cycle` for the sagittal hips (``hip_y``)."""
    tau = joint_torques(td, HIP_COLUMNS, limits).abs().sum(-1)
    return per_cycle_sum(td, tau, dt=dt)


def xcom_deviation_per_cycle(td: TensorDictBase, dt: float | None = None) -> torch.Tensor:
    """Table I "accumulated ΔXcom during one cycle" (m) ``[B]``: per gait cycle
    ``Σ_samples |ΔXcom|`` at the 25 ms samples, averaged over the complete cycles."""
    return per_cycle_sum(td, delta_xcom(td).abs(), dt=dt)


def velocity_deviation_pct(td: TensorDictBase, v_ref: float = V_REF, window: float = 10.0,
                           dt: float | None = None) -> torch.Tensor:
    """Table I "velocity deviation during 10 seconds" (%) ``[B]``:
    ``|mean(V) - V_ref| / V_ref * 100``, ``V`` the forward CoM speed at every valid control step
    of the first ``window`` s of cyclic walking (rows from the first one in cyclic walking mode,
    ``round(window / dt)`` of them, or as many as the episode has); ``NaN`` without cyclic walking."""
    dt = control_dt(td) if dt is None else dt
    cyc = cyclic_walking(td) & episode_mask(td)
    T = cyc.shape[1]
    first = torch.where(cyc.any(1), cyc.to(torch.int64).argmax(1), torch.full_like(cyc[:, 0], T, dtype=torch.int64))
    t = torch.arange(T, device=cyc.device)
    win = cyc & (t[None] >= first[:, None]) & (t[None] < first[:, None] + round(window / dt))
    mean = _masked_mean(forward_speed(td), win)
    return (mean - v_ref).abs() / v_ref * 100.0


def table1(td: TensorDictBase, v_ref: float = V_REF, limits=None, dt: float | None = None) -> TensorDict:
    """The Table I metrics ``[B]``: ``ankle_torque_per_cycle``, ``hip_torque_per_cycle``,
    ``velocity_deviation_pct``, ``xcom_deviation_per_cycle``."""
    return TensorDict({
        "ankle_torque_per_cycle": ankle_torque_per_cycle(td, limits, dt=dt),
        "hip_torque_per_cycle": hip_torque_per_cycle(td, limits, dt=dt),
        "velocity_deviation_pct": velocity_deviation_pct(td, v_ref, dt=dt),
        "xcom_deviation_per_cycle": xcom_deviation_per_cycle(td, dt=dt),
    }, batch_size=td.batch_size[:1])


# -- two controllers on the same seeds ------------------------------------------------------------

def _value(x: torch.Tensor) -> float | None:
    v = float(x)
    return v if math.isfinite(v) else None


def table1_comparison(before: dict, after: dict) -> dict:
    """The paper's Table I from two :func:`~b4lc_torch.metrics.summary.summarise` results on the same seeds.

    Rows ``"before"`` / ``"after"``: per metric the mean and (population) std over the episodes
    where it is defined, and ``n`` episodes; ``"improvement"``: ``(after - before) / before``
    of the means in % (negative = less torque, less deviation: better on every column).
    """
    rows = {}
    for label, result in (("before", before), ("after", after)):
        rows[label] = {}
        for k in TABLE1_KEYS:
            v = torch.tensor([e[k] for e in result["episodes"] if e[k] is not None], dtype=torch.float64)
            rows[label][k] = {"mean": _value(v.mean()) if v.numel() else None,
                              "std": _value(v.std(unbiased=False)) if v.numel() else None,
                              "n": int(v.numel())}
    rows["improvement"] = {}
    for k in TABLE1_KEYS:
        b, a = rows["before"][k]["mean"], rows["after"][k]["mean"]
        rows["improvement"][k] = None if a is None or not b else 100.0 * (a - b) / abs(b)
    return rows


def paired_comparison(before: dict, after: dict, steps: int = 30, keys=TABLE1_KEYS) -> dict:
    """Per-seed paired comparison of two :func:`~b4lc_torch.metrics.summary.summarise` results on the same seeds.

    Per metric of ``keys``: over the seeds where both are defined, ``n``, the mean and std of the
    differences ``after - before`` (``diff_mean``, ``diff_std``), ``change_pct`` (``diff_mean``
    relative to the before mean) and the two-sided p-values of the paired t-test (``p_t``) and of
    Wilcoxon's signed-rank test (``p_wilcoxon``). ``success``: the discordant pairs
    (``after_only``, ``before_only``: seeds on which only one of the two walked ``steps`` steps
    without falling) and the exact McNemar
    p-value (``p_mcnemar``, binomial on the discordant pairs).
    """
    from scipy import stats

    b_by_seed = {e["seed"]: e for e in before["episodes"]}
    pairs = [(b_by_seed[e["seed"]], e) for e in after["episodes"] if e["seed"] in b_by_seed]
    out = {}
    for k in keys:
        d = [(b[k], a[k]) for b, a in pairs if b[k] is not None and a[k] is not None]
        row = {"n": len(d), "diff_mean": None, "diff_std": None, "change_pct": None, "p_t": None,
               "p_wilcoxon": None}
        if d:
            x = torch.tensor(d, dtype=torch.float64)
            diff = x[:, 1] - x[:, 0]
            row.update(diff_mean=float(diff.mean()), diff_std=float(diff.std(unbiased=False)))
            if float(x[:, 0].mean()):
                row["change_pct"] = 100.0 * float(diff.mean()) / abs(float(x[:, 0].mean()))
            if len(d) > 1 and float(diff.std()) > 0:
                row["p_t"] = _value(torch.tensor(stats.ttest_rel(x[:, 1], x[:, 0]).pvalue))
                row["p_wilcoxon"] = _value(torch.tensor(stats.wilcoxon(diff.numpy()).pvalue))
        out[k] = row
    walked = [(_walked(b, steps), _walked(a, steps)) for b, a in pairs]
    after_only = sum(1 for b, a in walked if a and not b)
    before_only = sum(1 for b, a in walked if b and not a)
    n = after_only + before_only
    out["success"] = {"n": len(pairs), "after_only": after_only, "before_only": before_only,
                      "p_mcnemar": float(stats.binomtest(after_only, n, 0.5).pvalue) if n else 1.0}
    return out


def _walked(episode: dict, steps: int) -> bool:
    return not episode["fell"] and episode["steps"] >= steps
