"""Text and CSV of the metrics (:mod:`b4lc_torch.metrics`): the per-episode table and summary of an
evaluation, the gait report beside human walking, the paper's Table I and the per-seed paired
comparison of two controllers. Figures: :mod:`b4lc_torch.plots`.
"""
from __future__ import annotations

from pathlib import Path

from b4lc_torch.metrics.gait import GAIT_KEYS, HUMAN_WALK
from b4lc_torch.metrics.table1 import TABLE1_KEYS

__all__ = ["format_table", "format_gait_report", "format_table1", "format_paired", "write_table1_csv"]

GAIT_UNITS = {"step_time": "s", "step_length": "m", "peak_grf_bw": "BW", "stance_knee_flexion": "rad",
              "swing_knee_flexion": "rad", "pelvis_excursion": "m"}
TABLE1_HEADERS = ("ankle torque / cycle (N m)", "hip torque / cycle (N m)",
                  "velocity deviation (%)", "ΔXcom / cycle (m)")


def format_table(result: dict) -> str:
    """The per-episode table and the summary lines of a :func:`~b4lc_torch.metrics.summary.summarise` result."""
    def f(v, fmt):
        width = fmt.split(".")[0]
        return format("-" if v is None else format(v, fmt.lstrip("0123456789")), f">{width or 0}")

    head = (f"{'seed':>5} {'steps':>5} {'fell':>5} {'speed':>7} {'vdev%':>7} "
            f"{'ankle/cyc':>10} {'hip/cyc':>10} {'dXcom/cyc':>10} {'flight':>6}")
    lines = [head, "-" * len(head)]
    for e in result["episodes"]:
        lines.append(f"{e['seed']:>5} {e['steps']:>5} {str(e['fell']):>5} {f(e['mean_speed'], '7.3f')} "
                     f"{f(e['velocity_deviation_pct'], '7.2f')} {f(e['ankle_torque_per_cycle'], '10.1f')} "
                     f"{f(e['hip_torque_per_cycle'], '10.1f')} {f(e['xcom_deviation_per_cycle'], '10.3f')} "
                     f"{f(e['flight_fraction'], '6.2f')}")
    s = result["summary"]
    lines.append("-" * len(head))
    lines.append(f"success rate {s['success_rate']:.2f} | mean speed {f(s['mean_speed'], '.3f')} m/s | "
                 f"velocity deviation {f(s['velocity_deviation_pct'], '.2f')} % | ankle "
                 f"{f(s['ankle_torque_per_cycle'], '.1f')} N m/cycle | hip {f(s['hip_torque_per_cycle'], '.1f')} "
                 f"N m/cycle | dXcom {f(s['xcom_deviation_per_cycle'], '.3f')} m/cycle | flight "
                 f"{f(s['flight_fraction'], '.2f')} | contact {f(s['contact_time'], '.3f')} s")
    if s["falls"]:
        lines.append(f"falls {s['falls']}: peak speed in the last second {f(s['fall_end_peak_speed'], '.2f')} "
                     f"m/s, swing foot on the ground {f(s['fall_end_swing_contact'], '.3f')} s in the last 0.8 s")
    return "\n".join(lines)


def format_gait_report(summary: dict) -> str:
    """The gait report of a :func:`~b4lc_torch.metrics.summary.summarise` summary beside the human
    reference (:data:`~b4lc_torch.metrics.gait.HUMAN_WALK`)."""
    lines = [f"{'gait report (cyclic walking)':<32}{'measured':>10}{'human walk':>14}"]
    for k in GAIT_KEYS:
        v, (lo, hi) = summary[k], HUMAN_WALK[k]
        unit = GAIT_UNITS.get(k, "")
        human = f"{lo:g}" if lo == hi else f"{lo:g}-{hi:g}"
        lines.append(f"{k:<32}{'-' if v is None else format(v, '.3f'):>10}{human:>14} {unit}".rstrip())
    return "\n".join(lines)


def format_table1(rows: dict, names: tuple[str, str] = ("before", "after")) -> str:
    """Table I as text: before / after ``mean ± std`` and the improvement row."""
    width = 28
    lines = [f"{'Table I':<24}" + "".join(f"{h:>{width}}" for h in TABLE1_HEADERS)]
    for label, name in zip(("before", "after"), names):
        cells = []
        for k in TABLE1_KEYS:
            c = rows[label][k]
            cells.append("-" if c["mean"] is None else f"{c['mean']:.4g} ± {c['std']:.3g}")
        lines.append(f"{label + ' (' + name + ')':<24}" + "".join(f"{x:>{width}}" for x in cells))
    imp = [("-" if rows["improvement"][k] is None else f"{rows['improvement'][k]:+.1f} %") for k in TABLE1_KEYS]
    lines.append(f"{'improvement':<24}" + "".join(f"{x:>{width}}" for x in imp))
    return "\n".join(lines)


def format_paired(rows: dict, names: tuple[str, str] = ("before", "after")) -> str:
    """A :func:`~b4lc_torch.metrics.table1.paired_comparison` as text: one line per metric, then the success pairs."""
    lines = [f"paired per seed ({names[1]} - {names[0]})"]
    for k, r in rows.items():
        if k == "success":
            continue
        if r["diff_mean"] is None:
            lines.append(f"  {k:<28} -")
            continue
        change = "-" if r["change_pct"] is None else f"{r['change_pct']:+.1f} %"
        p_t = "-" if r["p_t"] is None else f"{r['p_t']:.2g}"
        p_w = "-" if r["p_wilcoxon"] is None else f"{r['p_wilcoxon']:.2g}"
        lines.append(f"  {k:<28} {r['diff_mean']:+.4g} ± {r['diff_std']:.3g} ({change}, n {r['n']}): "
                     f"paired t p = {p_t}, Wilcoxon p = {p_w}")
    s = rows["success"]
    lines.append(f"  walked: only {names[1]} {s['after_only']}, only {names[0]} {s['before_only']} "
                 f"of {s['n']} seeds: exact McNemar p = {s['p_mcnemar']:.2g}")
    return "\n".join(lines)


def write_table1_csv(rows: dict, path: str | Path, names: tuple[str, str] = ("before", "after")) -> None:
    """Table I as CSV: one row per (row, metric) with mean, std, n (improvement: mean only)."""
    import csv

    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["row", "controller", "metric", "mean", "std", "n"])
        for label, name in zip(("before", "after"), names):
            for k in TABLE1_KEYS:
                c = rows[label][k]
                w.writerow([label, name, k, c["mean"], c["std"], c["n"]])
        for k in TABLE1_KEYS:
            w.writerow(["improvement_pct", "", k, rows["improvement"][k], "", ""])
