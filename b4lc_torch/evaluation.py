"""Batched evaluation episodes of a B4LC controller and their Table I summary.

``rollout_batch`` runs one episode of each robot of a batched env (robot i seeded ``seed + i``)
until every robot has ended it (a fall, ``steps`` walking steps, or the time limit): evaluation,
the PSO problem and the EM-RL episodes all roll out through it. ``run_episodes`` does so for a
preset;
``summarise`` turns the rollout into per-episode rows and their means with the metrics of
:mod:`b4lc_torch.fitness`.
"""
from __future__ import annotations

import contextlib
import functools
import math
from collections.abc import Callable, Sequence
from pathlib import Path

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.utils import NestedKey
from torchrl.envs import EnvBase

from b4lc_torch import fitness as F
from b4lc_torch.control.controller import B4LC
from b4lc_torch.control import load_controller
from b4lc_torch.envs import make_env

__all__ = ["EPISODE_KEYS", "SUMMARY_KEYS", "FALL_KEYS", "GAIT_KEYS", "HUMAN_WALK", "WALK_BOUNDS", "TABLE1_KEYS",
           "body_weight", "actuator_limits", "closed_loop_step", "rollout_batch", "EpisodeProblem", "evaluate_episodes",
           "run_episodes", "summarise", "episode_metrics", "summarise_metrics", "format_table", "format_gait_report", "walk_violation", "episode_walk_violations", "is_walk",
           "table1_comparison", "format_table1", "paired_comparison", "format_paired", "write_table1_csv",
           "torch_threads"]

#: Summary means over the episodes that fell only: how they fell (:func:`fitness.end_peak_speed`).
FALL_KEYS = ("end_peak_speed", "end_swing_contact")
#: The gait report (:func:`fitness.gait_report`): per episode and as summary means.
GAIT_KEYS = ("flight_fraction", "double_support_fraction", "stance_fraction", "step_time", "step_length",
             "peak_grf_bw", "stance_knee_flexion", "swing_knee_flexion", "pelvis_excursion")
#: Human level walking at about 1.2 m/s, ``(low, high)`` of typical adult values, beside the gait
#: report. Sources: Winter, *Biomechanics and Motor Control of Human Movement* (4th ed. 2009),
#: ch. 5 and appendix A (step and stride times, stance and double support, knee angles, vertical
#: ground reaction force); Perry & Burnfield, *Gait Analysis* (2nd ed. 2010), ch. 2-4 (stance 60 %,
#: double support 2 x 10 %, knee 15-20 deg loading response and 60-65 deg in swing); Gard &
#: Childress 1997 (vertical pelvis excursion 4-5 cm).
HUMAN_WALK = {
    "flight_fraction": (0.0, 0.0), "double_support_fraction": (0.20, 0.24),
    "stance_fraction": (0.60, 0.62), "step_time": (0.50, 0.58), "step_length": (0.65, 0.75),
    "peak_grf_bw": (1.05, 1.2), "stance_knee_flexion": (0.26, 0.35),
    "swing_knee_flexion": (1.05, 1.13), "pelvis_excursion": (0.04, 0.05),
}
#: What counts as a human-like walk for this biped, per summary key: ``(low, high, scale)`` with
#: ``None`` for an open side; ``scale`` is the size of a violation that costs 1 in
#: :func:`walk_violation` (so bounds in s, rad, BW and fractions weigh alike).
WALK_BOUNDS = {
    "mean_speed": (1.08, 1.32, 0.1), "flight_fraction": (None, 0.02, 0.02),
    "double_support_fraction": (0.12, None, 0.05), "stance_fraction": (0.55, 0.68, 0.05),
    "step_time": (0.45, 0.65, 0.05), "peak_grf_bw": (None, 1.5, 0.2),
    "stance_knee_flexion": (0.1, 0.5, 0.1), "swing_knee_flexion": (None, 1.3, 0.1),
}
GAIT_UNITS = {"step_time": "s", "step_length": "m", "peak_grf_bw": "BW", "stance_knee_flexion": "rad",
              "swing_knee_flexion": "rad", "pelvis_excursion": "m"}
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


@contextlib.contextmanager
def torch_threads(n: int = 1):
    """Run the block with ``torch.set_num_threads(n)``, then restore the previous count.

    The controller's tensors are a few rows per robot: torch's intra-op worker threads gain
    nothing on them and only compete for the cores with the threads on which MuJoCo steps the
    robots (about 8 % of a PSO evaluation's wall time on 2 cores).
    """
    previous = torch.get_num_threads()
    torch.set_num_threads(n)
    try:
        yield
    finally:
        torch.set_num_threads(previous)


def closed_loop_step(env: EnvBase, policy: B4LC, root: TensorDictBase, inputs: dict | None = None
                     ) -> tuple[TensorDictBase, TensorDictBase]:
    """One control step of ``policy`` on ``env`` without a primer transform: the step's row
    (``policy`` then ``env.step`` of ``root``) and the next root: the env's observations and the
    policy's next state, with the ``inputs`` entries carried over (a structure-only clone of
    ``"next"``, so the row stays as it was)."""
    td = env.step(policy(root))
    nxt = td.get("next").clone(recurse=False)
    del nxt["reward"]
    for key, value in (inputs or {}).items():
        nxt.set(key, value)
    return td, nxt


def rollout_batch(policy: B4LC, task: str = "walk", num_envs: int = 1, seed: int = 0, *,
                  time_limit: float = 40.0, max_steps: int | None = None,
                  inputs: dict | None = None, keys: Sequence[NestedKey] | None = None,
                  on_step: Callable[[EnvBase, TensorDictBase], None] | None = None,
                  progress: str | None = None, **env_kwargs) -> TensorDictBase:
    """One episode of each of ``num_envs`` robots (robot i seeded ``seed + i``), batched: the
    ``[B, T]`` tensordict of ``policy`` then ``env.step``, until every robot is done.

    The robots run in one :func:`~b4lc_torch.envs.make_env` env (``env_kwargs``: ``step_limit``,
    ``max_height``...); a robot whose episode has ended is frozen by the env until all are done (or ``max_steps`` control steps, default
    ``ceil(time_limit / dt) + 1``). ``inputs`` are extra root entries that every step carries,
    e.g. ``{("b4lc", "motor_params"): params}`` (one PSO particle per robot). ``keys``: keep
    only these entries of every step (default: all), e.g. :data:`~b4lc_torch.fitness.FITNESS_KEYS`;
    stacking thousands of steps of every entry costs ~10 % of a PSO iteration. ``on_step(env, td)``
    is called after every step with its row, before the next one (e.g. to push robots through
    ``env.physics[i]`` once their controller reaches a mode, :class:`~b4lc_torch.perturbations.CyclicPush`).
    ``progress``: a tqdm bar of that name over the robots whose episode has ended (None: none).
    """
    from tqdm.auto import tqdm

    dt = policy.dt
    env = make_env(task, num_envs=int(num_envs), seed=int(seed), control_timestep=dt,
                   time_limit=float(time_limit), **env_kwargs)
    max_steps = math.ceil(time_limit / dt - 1e-9) + 1 if max_steps is None else int(max_steps)
    rows = []
    bar = tqdm(total=int(num_envs), desc=progress, unit="robot", disable=progress is None, dynamic_ncols=True)
    try:
        with torch.no_grad(), torch_threads(1):
            # One episode per robot and no auto-reset: the zero (standing) controller state is
            # set here once, which is what the policy's primer would do at each reset.
            td = env.reset().update(policy.state_spec(env.batch_size).zero())
            for key, value in (inputs or {}).items():
                td.set(key, value)
            for _ in range(max_steps):
                td, root = closed_loop_step(env, policy, td, inputs)
                if on_step is not None:
                    on_step(env, td)
                rows.append(td if keys is None else td.select(*keys))
                done = td.get(("next", "done"))
                if progress is not None:  # no extra reduction per step on the training loops' path
                    ended = int(done.sum())
                    if ended > bar.n:  # update(0) would redraw every 0.1 s, flooding a log file
                        bar.update(ended - bar.n)
                if bool(done.all()):
                    break
                td = root
    finally:
        bar.close()
        env.close()
    return torch.stack(rows, dim=1)


def run_episodes(controller: B4LC | str | Path = "hand_tuned", task: str = "walk", episodes: int = 10,
                 seed: int = 0, steps: int | None = 30, time_limit: float = 40.0,
                 max_height: float | None = None, cfv: str | None = None,
                 max_steps: int | None = None, progress: str | None = None, **env_kwargs) -> TensorDictBase:
    """Roll out ``episodes`` robots (robot i seeded ``seed + i``) with ``controller`` (a
    :class:`B4LC`, or a preset name / YAML path loaded with ``cfv``) and return the ``[B, T]``
    rollout tensordict of :func:`rollout_batch`.

    An episode ends at a fall, at ``steps`` walking steps (``step_limit``; ``None``: no limit)
    or after ``time_limit`` s. ``max_height`` (rough only) is the terrain height; further
    ``env_kwargs`` go to ``make_env``; ``progress`` names a bar (:func:`rollout_batch`).
    """
    if not isinstance(controller, B4LC):
        controller = load_controller(controller, cfv=cfv)
    if task not in ("walk", "rough", "slope"):
        raise ValueError(f"task must be 'walk' or 'rough', got {task!r}")
    kwargs = dict(env_kwargs)
    if task == "rough" and max_height is not None:
        kwargs["max_height"] = max_height
    if steps is not None:
        kwargs["step_limit"] = int(steps)
    return rollout_batch(controller, task, episodes, seed, time_limit=time_limit, max_steps=max_steps,
                         progress=progress, **kwargs)


class EpisodeProblem:
    """Evaluation episodes of a task, for :func:`evaluate_episodes` in this process or on workers
    (:func:`b4lc_torch.workers.make_workers`: a picklable ``functools.partial`` of this class).

    :meth:`robot_metrics` runs ``n`` robots seeded ``seed`` (:func:`run_episodes` with this
    problem's task, ``steps``, ``time_limit``, ``max_height`` and env kwargs) and returns their
    :func:`episode_metrics`; controllers are loaded once per (preset, cfv, ablation). ``progress``:
    a bar per batch (each worker its own) over the robots whose episode has ended.
    """

    def __init__(self, task: str = "walk", steps: int | None = 30, time_limit: float = 40.0,
                 max_height: float | None = None, compile: bool = False, progress: bool = False,
                 **env_kwargs):
        self.task, self.steps, self.time_limit, self.max_height = task, steps, time_limit, max_height
        self.compile, self.progress, self.env_kwargs = compile, progress, env_kwargs
        self._controllers = {}

    def controller(self, name: B4LC | str | Path, cfv: str | None = None, ablate: Sequence[str] = ()) -> B4LC:
        if isinstance(name, B4LC):
            return name
        key = (str(name), cfv, tuple(ablate))
        if key not in self._controllers:
            self._controllers[key] = load_controller(name, cfv=cfv, compile=self.compile,
                                                     ablate_units=list(ablate))
        return self._controllers[key]

    def robot_metrics(self, seed: int, n: int, controller: B4LC | str | Path = "hand_tuned",
                      cfv: str | None = None, ablate: Sequence[str] = (), push_force=None,
                      push_time=0.0, push_duration: float = 0.2) -> TensorDict:
        """``[n]`` :func:`episode_metrics`, plus ``pushed`` [n] with a push (``push_force`` N,
        ``push_time`` s after each robot's cyclic walking starts, one value or ``[n]``,
        :class:`~b4lc_torch.perturbations.CyclicPush`)."""
        from b4lc_torch.perturbations import CyclicPush

        policy = self.controller(controller, cfv, ablate)
        push = None if push_force is None else CyclicPush(push_force, push_time, push_duration)
        td = run_episodes(policy, task=self.task, episodes=n, seed=seed, steps=self.steps,
                          time_limit=self.time_limit, max_height=self.max_height, on_step=push,
                          progress=f"robots {seed}-{seed + n - 1}" if self.progress else None,
                          **self.env_kwargs)
        out = episode_metrics(td, steps=30 if self.steps is None else self.steps, v_ref=policy.v_ref)
        if push is not None:
            out.set("pushed", push.pushed)
        return out


def evaluate_episodes(controller: B4LC | str | Path, episodes: int, seed: int = 0, *, cfv: str | None = None,
                      ablate: Sequence[str] = (), push: dict | None = None, workers=None,
                      **problem_kwargs) -> dict:
    """:func:`summarise` of ``episodes`` robots (robot i seeded ``seed + i``) of ``controller``:
    on ``workers`` (from :func:`b4lc_torch.workers.make_workers` with a factory of
    :class:`EpisodeProblem` of the same ``problem_kwargs``; ``controller`` then a preset name or
    path) or, with ``workers=None``, in this process. ``push``: ``{"push_force", "push_time",
    "push_duration"}``; the result then has ``push.pushed``, the robots pushed. The same seeds
    give the same result, split or not."""
    kwargs = dict(controller=controller, cfv=cfv, ablate=tuple(ablate), **(push or {}))
    if workers is None:
        metrics = EpisodeProblem(**problem_kwargs).robot_metrics(seed, episodes, **kwargs)
    else:
        metrics = workers.run("robot_metrics", seed, episodes, **kwargs)
    steps = problem_kwargs.get("steps", 30)
    result = summarise_metrics(metrics, seed=seed, steps=30 if steps is None else steps)
    if push is not None:
        result["pushed"] = int(metrics["pushed"].sum())
    return result


def _value(x: torch.Tensor) -> float | None:
    v = float(x)
    return v if math.isfinite(v) else None


def _nanmean(values: list[float | None]) -> float | None:
    finite = [v for v in values if v is not None]
    return sum(finite) / len(finite) if finite else None


def summarise(td: TensorDictBase, seed: int = 0, steps: int = 30, v_ref: float = F.V_REF,
              limits=None) -> dict:
    """Per-episode metrics and their means over episodes (JSON-ready; ``None`` for NaN).

    Per episode i: ``seed`` (``seed + i``), ``steps`` (s_w), ``fell``, ``mean_speed`` (forward
    CoM speed over walking steps 5-30, :func:`fitness.mean_speed`), ``velocity_deviation_pct``
    (first 10 s of cyclic walking) and the per-cycle ``ankle_torque_per_cycle``,
    ``hip_torque_per_cycle`` (N m, torques clipped to ``limits``, default the actuator limits)
    and ``xcom_deviation_per_cycle`` (m) of Table I, and ``flight_fraction`` (share of cyclic
    walking with no foot on the ground, :func:`fitness.flight_fraction`) and ``contact_time``
    (ground contact per step in cyclic walking, s, :func:`fitness.contact_time`), and how the
    episode ended: ``end_peak_speed`` (m/s, highest CoM speed in its last second) and
    ``end_swing_contact`` (s a swing foot bore weight in its last 0.8 s). Summary:
    ``success_rate`` (fraction with ``steps`` walking steps and no fall), the NaN-skipping
    mean of each metric of :data:`SUMMARY_KEYS`, ``falls`` and the means of :data:`FALL_KEYS`
    over the falls (``fall_end_peak_speed``, ``fall_end_swing_contact``; None without falls).
    """
    return summarise_metrics(episode_metrics(td, steps=steps, v_ref=v_ref, limits=limits), seed=seed,
                             steps=steps)


def episode_metrics(td: TensorDictBase, steps: int = 30, v_ref: float = F.V_REF, limits=None) -> TensorDict:
    """The per-episode metrics of :func:`summarise` as a ``[B]`` TensorDict (``steps``: s_w,
    ``fell``, then the metric keys of :data:`EPISODE_KEYS`): each robot's own, so a batch split
    into shares (:class:`EpisodeProblem`) gives the same rows as the whole batch."""
    limits = actuator_limits() if limits is None else limits
    t1 = F.table1(td, v_ref=v_ref, limits=limits)
    gait = F.gait_report(td, body_weight())
    metrics = {"steps": F.walking_steps(td), "fell": F.fell(td),
               "mean_speed": F.mean_speed(td, first_step=5, last_step=steps),
               **{k: t1[k] for k in ("velocity_deviation_pct", "ankle_torque_per_cycle",
                                     "hip_torque_per_cycle", "xcom_deviation_per_cycle")},
               "contact_time": F.contact_time(td),
               "end_peak_speed": F.end_peak_speed(td), "end_swing_contact": F.end_swing_contact(td),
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


def format_table(result: dict) -> str:
    """The per-episode table and the summary lines of a :func:`summarise` result."""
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


def walk_violation(values: dict) -> float:
    """How far a result (an episode row or a summary) is outside :data:`WALK_BOUNDS`: the sum of
    each bound's excess over its scale (0 inside all bounds; a missing value costs 5)."""
    cost = 0.0
    for k, (lo, hi, scale) in WALK_BOUNDS.items():
        v = values.get(k)
        if v is None:
            cost += 5.0
            continue
        cost += (max(0.0, lo - v) if lo is not None else 0.0) / scale
        cost += (max(0.0, v - hi) if hi is not None else 0.0) / scale
    return cost


def episode_walk_violations(td: TensorDictBase, steps: int = 30, v_ref: float = F.V_REF) -> torch.Tensor:
    """:func:`walk_violation` of each episode of a rollout ``[B]`` (float64), for a gait term in a
    fitness (``tune_reflexes.py --gait-weight``, the PSO's ``trainer.k7``)."""
    episodes = summarise(td, steps=steps, v_ref=v_ref)["episodes"]
    return torch.tensor([walk_violation(e) for e in episodes], dtype=torch.float64)


def is_walk(values: dict) -> bool:
    """Whether a result lies inside every bound of :data:`WALK_BOUNDS`."""
    return walk_violation(values) == 0.0


def format_gait_report(summary: dict) -> str:
    """The gait report of a :func:`summarise` summary beside the human reference (:data:`HUMAN_WALK`)."""
    lines = [f"{'gait report (cyclic walking)':<32}{'measured':>10}{'human walk':>14}"]
    for k in GAIT_KEYS:
        v, (lo, hi) = summary[k], HUMAN_WALK[k]
        unit = GAIT_UNITS.get(k, "")
        human = f"{lo:g}" if lo == hi else f"{lo:g}-{hi:g}"
        lines.append(f"{k:<32}{'-' if v is None else format(v, '.3f'):>10}{human:>14} {unit}".rstrip())
    return "\n".join(lines)


TABLE1_KEYS = ("ankle_torque_per_cycle", "hip_torque_per_cycle", "velocity_deviation_pct",
               "xcom_deviation_per_cycle")
TABLE1_HEADERS = ("ankle torque / cycle (N m)", "hip torque / cycle (N m)",
                  "velocity deviation (%)", "ΔXcom / cycle (m)")


def table1_comparison(before: dict, after: dict) -> dict:
    """The paper's Table I from two :func:`summarise` results on the same seeds.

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


def paired_comparison(before: dict, after: dict, steps: int = 30, keys=TABLE1_KEYS) -> dict:
    """Per-seed paired comparison of two :func:`summarise` results on the same seeds.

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


def format_paired(rows: dict, names: tuple[str, str] = ("before", "after")) -> str:
    """A :func:`paired_comparison` as text: one line per metric, then the success pairs."""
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
