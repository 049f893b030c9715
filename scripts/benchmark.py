"""Physics throughput of the biped: raw ``mujoco.rollout`` vs the batched TorchRL env vs TorchRL's
stock ``DMControlWrapper`` (CleanRL style: one file, read it top to bottom).

Every configuration simulates the same model for the same number of *physics* steps
(``--steps``; physics steps = env steps x N x n_substeps, n_substeps = control / physics timestep),
from the same initial states (robot i is ``suites.load("biped", task, task_kwargs={"random": seed + i})``
after its reset), with zero torques. Zero-torque robots fall within ~0.7 s; nothing is reset, the
fallen robots keep being simulated (a reset would time resets, not steps). Row (d) and its
replayed ceiling simulate the robots B4LC walks.

    (a) mujoco.rollout.Rollout(nthread=...)  batch of 32, 1 thread and all cores: the ceiling;
                                             and on all cores called once per control step, as a
                                             closed loop must: the ceiling of any env at that step;
                                             and so, replaying the states and controls of row (d):
                                             the ceiling of that closed loop
    (b) make_env(task, num_envs=N)           env.step_and_maybe_reset, as TorchRL's collectors
                                             step an env; with --control-timestep also at that
                                             coarser control step
    (c) DMControlWrapper(suites.load(...))   one robot, stepped serially
    (d) env + controller in the loop         bench_policy: the hand-tuned B4LC, torch.compile'd and
                                             eager (--no-policy skips it), then the env's step: the
                                             closed loop of rollout.rollout_batch (closed_loop_step)
    (e) the B4LC control step alone          the compiled controller on N robots' observations

Usage:  python scripts/benchmark.py --steps 64000 --sizes 1 8 32 --task walk --output bench.json
        [--control-timestep 0.01 0.025] [--rounds 5]

``--rounds R`` also times (d) compiled and its replayed ceiling in turn, R times per N, and reports
the median of the R ratios: on a machine whose speed drifts between rows this pairs each
closed-loop timing with a ceiling timed right beside it.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time
from typing import Callable, NamedTuple

import mujoco
import numpy as np
import torch
from mujoco import rollout as mj_rollout
from torchrl.envs import DMControlWrapper
from tqdm import tqdm

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
import suites  # noqa: E402
from b4lc_torch.envs import make_env  # noqa: E402
from b4lc_torch.envs.batched import CONTROL_SPEC  # noqa: E402
from b4lc_torch.rollout import closed_loop_step, torch_threads  # noqa: E402

ROLLOUT_BATCH = 32
# Falls, stalls and the time limit switched off: dm_control auto-resets (c) and the batched env
# stops simulating (b, d) a robot whose episode ended; here every robot keeps being simulated,
# like the fallen robots of (a).
NO_EPISODE_END = {"max_pitch": 1e3, "max_roll": 1e3, "min_height": 0.0, "stall_window": None,
                  "time_limit": float("inf")}


def parse_args() -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--steps", type=int, default=64_000, help="physics steps per configuration")
    p.add_argument("--sizes", type=int, nargs="+", default=[1, 8, 32], help="num_envs N of (b)")
    p.add_argument("--task", default="walk", choices=["walk", "rough"])
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--repeats", type=int, default=3, help="timed repeats per row; the best counts")
    p.add_argument("--threads", type=int, default=os.cpu_count(), help="'all cores' of (a)")
    p.add_argument("--no-policy", action="store_true", help="skip rows (d) and (e)")
    p.add_argument("--policy-sizes", type=int, nargs="+", default=[32, 128],
                   help="N of rows (d) and (e), each beside the per-call ceiling (a) at the same N")
    p.add_argument("--control-timestep", type=float, nargs="*", default=[],
                   help="extra (b) rows at N = max(--sizes) with these control steps (s; default 0.002)")
    p.add_argument("--rounds", type=int, default=0,
                   help="also time (d) compiled and its per-call ceiling in turn this many times per "
                        "--policy-sizes N and report the median ratio (0: off)")
    p.add_argument("--output", default=None, help="also write the rows and ratios to this JSON")
    return p.parse_args()


def best_time(run, repeats: int, setup=None) -> tuple[float, float]:
    """Best wall time of ``run()`` over ``repeats`` (``setup()`` before each, untimed), and the
    cores it kept busy (process CPU time / wall time): below ``threads`` means the machine was
    shared or the threads waited on each other (the GIL)."""
    best = (float("inf"), 0.0)
    for _ in range(repeats):
        if setup is not None:
            setup()
        cpu, start = time.process_time(), time.perf_counter()
        run()
        wall = time.perf_counter() - start
        best = min(best, (wall, (time.process_time() - cpu) / wall))
    return best


def row(name, n, threads, env_steps, physics_steps, timing, **extra) -> dict:
    seconds, cores = timing
    return {"config": name, "N": n, "threads": threads, "env_steps": env_steps,
            "physics_steps": physics_steps, "seconds": seconds, "cores_busy": cores,
            "physics_steps_per_s": physics_steps / seconds, **extra}


# -- (a) raw mujoco.rollout ---------------------------------------------------------------------

class Workload(NamedTuple):
    """A timed job: ``run()`` the timed part, ``setup()`` untimed before each run, ``finish()``
    releases what it holds and returns the row's counts (``env_steps``, ``physics_steps``, ``fallen``...);
    ``record()`` (closed loops only) runs it once untimed and returns its initial states, the
    control rows of every physics step and its final states, for :func:`rollout_workload`'s ``replay``."""
    run: Callable[[], None]
    setup: Callable[[], None] | None
    finish: Callable[[], dict]
    record: Callable[[], tuple[np.ndarray, np.ndarray, np.ndarray]] | None = None


def rollout_workload(task: str, steps: int, nthread: int, seed: int, per_call: int | None = None,
                     batch: int = ROLLOUT_BATCH, replay: tuple[np.ndarray, ...] | None = None
                     ) -> Workload:
    """One long rollout of every robot (``batch`` of them), or (``per_call``) one call per control
    step of ``per_call`` physics steps, each starting from the last call's states: what any
    closed-loop env must at least do, with the env's call arguments and no Python around the calls.

    Zero torques, unless ``replay = (initial [batch, nstate], controls [calls, batch, per_call,
    ncontrol], final [batch, nstate])`` of a closed loop (``Workload.record``): then the calls
    start from its initial states with its controls and must end in its final states (else
    ``RuntimeError``), i.e. they simulate exactly the states it simulated."""
    envs = [suites.load("biped", task, task_kwargs={"random": seed + i}) for i in range(batch)]
    for env in envs:
        env.reset()  # standing pose (and, for rough, this robot's terrain in its model)
    models = [env.physics.model.ptr for env in envs]
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    nstate = mujoco.mj_stateSize(models[0], spec)
    if replay is None:
        initial = np.empty((batch, nstate))
        for i, env in enumerate(envs):
            mujoco.mj_getState(models[i], env.physics.data.ptr, initial[i], spec)
        total = steps // batch
        nstep = per_call or total
        calls = total // nstep
        controls = np.zeros((1, batch, nstep, models[0].nu))  # skip_checks: no broadcasting
        control_spec = mujoco.mjtState.mjSTATE_CTRL
    else:
        initial, controls, final = replay
        calls, _, nstep, _ = controls.shape
        control_spec = CONTROL_SPEC
    # Preallocated outputs, so that the timing holds no page faults of fresh arrays.
    state = np.empty((batch, nstep, nstate))
    sensordata = np.empty((batch, nstep, models[0].nsensordata))
    start = initial.copy()
    datas = [mujoco.MjData(models[0]) for _ in range(nthread)]
    pool = mj_rollout.Rollout(nthread=nthread if nthread > 1 else 0)  # persistent pool

    def run():
        start[:] = initial
        for c in range(calls):
            pool.rollout(models, datas, start, controls[c % len(controls)], control_spec=control_spec,
                         skip_checks=True, nstep=nstep, initial_warmstart=None, state=state,
                         sensordata=sensordata, chunk_size=-(-batch // nthread))
            start[:] = state[:, -1]

    def finish():
        pool.close()
        return {"threads": nthread, "env_steps": calls, "physics_steps": batch * calls * nstep,
                "fallen": int((state[:, -1, 1 + 2] < 0.6).sum())}  # state = [time, qpos, ...]: pelvis z

    run()  # warm up the pool
    if replay is not None and not np.array_equal(state[:, -1], final):
        raise RuntimeError("the replayed rollout calls did not end in the closed loop's final states")
    return Workload(run, None, finish)


def timed_row(name: str, n: int, work: Workload, repeats: int) -> dict:
    timing = best_time(work.run, repeats, work.setup)
    counts = work.finish()
    return row(name, n, counts.pop("threads"), counts.pop("env_steps"), counts.pop("physics_steps"), timing,
               **counts)


def bench_rollout(task: str, steps: int, nthread: int, seed: int, repeats: int,
                  per_call: int | None = None, batch: int = ROLLOUT_BATCH, replay=None) -> dict:
    """Row (a): :func:`rollout_workload` timed."""
    name = ("(a) mujoco.rollout" if per_call is None and replay is None else
            f"(a) mujoco.rollout, {per_call} steps a call" if replay is None else
            "(a) mujoco.rollout, the closed loop's states and controls, a call per control step")
    work = rollout_workload(task, steps, nthread, seed, per_call, batch, replay)
    return timed_row(name, batch, work, repeats)


# -- (b) the project's batched env --------------------------------------------------------------

def step_loop(env, td, action, env_steps: int):
    """What a collector does: write the action, ``env.step_and_maybe_reset`` (the step and
    TorchRL's cached ``step_mdp``; no episode ends here, so no resets)."""
    for _ in range(env_steps):
        td.set("action", action)
        _, td = env.step_and_maybe_reset(td)
    return td


def bench_env(task: str, n: int, steps: int, seed: int, repeats: int,
              control_timestep: float | None = None) -> dict:
    kwargs = {} if control_timestep is None else {"control_timestep": control_timestep}
    env = make_env(task, num_envs=n, seed=seed, **NO_EPISODE_END, **kwargs)
    env_steps = steps // (n * env.n_substeps)
    action = torch.zeros(env.action_spec.shape)
    box = {}

    def setup():
        box["td"] = env.reset()
        step_loop(env, box["td"], action, 2)  # wake the thread pool up; the sims restart below
        box["td"] = env.reset()

    def run():
        box["td"] = step_loop(env, box["td"], action, env_steps)

    timing = best_time(run, repeats, setup)
    fallen = int((box["td"]["pelvis_pos"][:, 2] < 0.6).sum())
    threads = len(env._thread_datas)
    env.close()
    name = "(b) make_env" if control_timestep is None else f"(b) make_env, {control_timestep * 1e3:g} ms control"
    return row(name, n, threads, env_steps, env_steps * n * env.n_substeps, timing,
               fallen=fallen, control_timestep=env.control_timestep)


# -- (c) TorchRL's stock DMControlWrapper -------------------------------------------------------

def bench_dmcontrol(task: str, steps: int, seed: int, repeats: int) -> dict:
    env = DMControlWrapper(suites.load("biped", task,
                                       task_kwargs={"random": seed, **NO_EPISODE_END}))
    n_substeps = env._env._n_sub_steps
    env_steps = steps // n_substeps
    action = torch.zeros(env.action_spec.shape, dtype=env.action_spec.dtype)
    box = {}

    def run():
        box["td"] = step_loop(env, box["td"], action, env_steps)

    timing = best_time(run, repeats, setup=lambda: box.update(td=env.reset()))
    fallen = int(box["td"]["pelvis_pos"][2] < 0.6)
    return row("(c) DMControlWrapper", 1, 1, env_steps, env_steps * n_substeps, timing,
               fallen=fallen)


# -- (d) HOOK: env + controller in the loop -----------------------------------------------------

def b4lc_factory(compile: bool):
    """The policy of row (d): the hand-tuned B4LC on the env, and the reset that adds its zero
    (standing) state, as ``rollout.rollout_batch`` runs it (no primer transform in the loop)."""
    def factory(env):
        from b4lc_torch.control import load_controller
        policy = load_controller("hand_tuned", compile=compile)
        return env, policy, lambda: env.reset().update(policy.state_spec(env.batch_size).zero())
    return factory


def policy_workload(policy_factory, task: str, n: int, steps: int, seed: int) -> Workload:
    """(d) ``policy_factory(env) -> (env, policy, reset)``; the closed loop of
    ``rollout.rollout_batch`` (:func:`~b4lc_torch.rollout.closed_loop_step`: the policy,
    ``env.step``, the next root), no episode ends.

    Throughput still counts physics steps, so that (d) / (b) at the same N is the controller's cost.
    """
    base = make_env(task, num_envs=n, seed=seed, **NO_EPISODE_END)
    env, policy, reset = policy_factory(base)
    env_steps = steps // (n * base.n_substeps)
    box = {}

    def loop(td, count, on_step=None):
        with torch.no_grad(), torch_threads(1):
            for _ in range(count):
                _, td = closed_loop_step(env, policy, td)
                if on_step is not None:
                    on_step()
        return td

    def run():
        box["td"] = loop(box["td"], env_steps)

    def setup():
        # Two steps compile a torch.compile'd policy for the reset's and the steps' tensordicts
        # outside the timing; the robots restart below.
        box["td"] = loop(reset(), 2)
        box["td"] = reset()

    def record():
        setup()
        initial, controls = base._state.copy(), []
        box["td"] = loop(box["td"], env_steps, lambda: controls.append(base._ctrl.copy()))
        return initial, np.stack(controls), base._state.copy()

    def finish():
        env.close()
        return {"threads": base.num_threads, "env_steps": env_steps,
                "physics_steps": env_steps * n * base.n_substeps,
                "fallen": int((box["td"]["pelvis_pos"][:, 2] < 0.6).sum())}

    return Workload(run, setup, finish, record)


def bench_policy(policy_factory, task: str, n: int, steps: int, seed: int, repeats: int,
                 name: str = "(d) env + policy", ceiling_threads: int = 0) -> list[dict]:
    """Row (d), :func:`policy_workload` timed, and (``ceiling_threads`` > 0) its ceiling: row (a)
    of the same states and controls (``replay``) on that many threads."""
    work = policy_workload(policy_factory, task, n, steps, seed)
    replay = work.record() if ceiling_threads else None
    rows = [timed_row(name, n, work, repeats)]
    if replay is not None:
        rows.append(bench_rollout(task, steps, ceiling_threads, seed, repeats, batch=n, replay=replay))
    return rows


def interleaved_ratio(task: str, n: int, steps: int, seed: int, repeats: int, rounds: int,
                      nthread: int, policy_factory=None) -> dict:
    """(d) compiled / its ceiling (a) (the same states and controls, a call per control step, on
    ``nthread`` threads), timed ``rounds`` times in turn (each the best of ``repeats``) on one
    set-up of each: the median and range of the per-round ratios. Rows timed minutes apart
    scatter with whatever else the machine does; a pair timed back to back shares it.
    ``policy_factory`` defaults to the compiled B4LC."""
    loop = policy_workload(policy_factory or b4lc_factory(True), task, n, steps, seed)
    ceiling = rollout_workload(task, steps, nthread, seed, batch=n, replay=loop.record())
    ratios = []
    for _ in tqdm(range(rounds), desc=f"d/a, N={n}", unit="round", leave=False):
        seconds_a = best_time(ceiling.run, repeats, ceiling.setup)[0]
        seconds_d = best_time(loop.run, repeats, loop.setup)[0]
        ratios.append(seconds_a / seconds_d)
    ceiling.finish()
    loop.finish()
    return {"N": n, "rounds": rounds, "median": statistics.median(ratios), "min": min(ratios),
            "max": max(ratios), "ratios": ratios}


def bench_control_step(task: str, n: int, steps: int, seed: int, repeats: int) -> dict:
    """(e) the compiled B4LC control step alone on N robots' observations (no physics): the
    controller's share of a closed-loop step. Counts the physics steps its control steps stand for."""
    base = make_env(task, num_envs=n, seed=seed, **NO_EPISODE_END)
    env, policy, reset = b4lc_factory(True)(base)
    td = reset()
    env_steps = steps // (n * base.n_substeps)

    def run():
        with torch.no_grad(), torch_threads(1):
            for _ in range(env_steps):
                policy(td)

    run()  # compiles outside the timing
    timing = best_time(run, repeats)
    env.close()
    return row("(e) B4LC control step alone (compiled)", n, 1, env_steps, env_steps * n * base.n_substeps,
               timing, fallen=0)


# -- main ---------------------------------------------------------------------------------------

def markdown(rows: list[dict], ceiling: float) -> str:
    lines = ["| config | N | threads | cores busy | env steps | physics steps | s | physics steps/s "
             "| / (a) all cores |", "|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        lines.append(f"| {r['config']} | {r['N']} | {r['threads']} | {r['cores_busy']:.2f} | "
                     f"{r['env_steps']} | "
                     f"{r['physics_steps']} | {r['seconds']:.3f} | {r['physics_steps_per_s']:,.0f} | "
                     f"{r['physics_steps_per_s'] / ceiling:.2f} |")
    return "\n".join(lines)


def main():
    args = parse_args()
    torch.set_num_threads(1)  # torch does no heavy lifting here; keep its pool off the cores
    print(f"# biped '{args.task}', {args.steps} physics steps per config, best of {args.repeats}; "
          f"{os.cpu_count()} cores, {platform.processor() or platform.machine()}, "
          f"mujoco {mujoco.__version__}, torch {torch.__version__}")
    rows = [bench_rollout(args.task, args.steps, 1, args.seed, args.repeats)]
    if args.threads > 1:
        rows.append(bench_rollout(args.task, args.steps, args.threads, args.seed, args.repeats))
    suite_env = suites.load("biped", args.task)  # the default control step, in physics steps
    n_substeps = round(suite_env.control_timestep() / suite_env.physics.timestep())
    per_call = bench_rollout(args.task, args.steps, args.threads, args.seed, args.repeats,
                             per_call=n_substeps)
    rows.append(per_call)
    rows += [bench_env(args.task, n, args.steps, args.seed, args.repeats) for n in args.sizes]
    rows += [bench_env(args.task, max(args.sizes), args.steps, args.seed, args.repeats, dt)
             for dt in args.control_timestep]
    rows.append(bench_dmcontrol(args.task, args.steps, args.seed, args.repeats))
    ceilings = {}
    if not args.no_policy:
        rows += bench_policy(b4lc_factory(False), args.task, max(args.sizes), args.steps, args.seed,
                             args.repeats, "(d) env + B4LC (eager)")
        for n_pol in args.policy_sizes:
            loop_row, ceilings[n_pol] = bench_policy(b4lc_factory(True), args.task, n_pol, args.steps,
                                                     args.seed, args.repeats, "(d) env + B4LC (compiled)",
                                                     ceiling_threads=args.threads)
            rows += [ceilings[n_pol], loop_row]
            rows.append(bench_control_step(args.task, n_pol, args.steps, args.seed, args.repeats))

    a_all = rows[1 if args.threads > 1 else 0]["physics_steps_per_s"]
    b_big = next(r["physics_steps_per_s"] for r in rows
                 if r["config"].startswith("(b)") and r["N"] == max(args.sizes))
    c = next(r["physics_steps_per_s"] for r in rows if r["config"].startswith("(c)"))
    n = max(args.sizes)
    ratios = {f"b(N={n}) / a(all cores)": b_big / a_all, f"b(N={n}) / c": b_big / c}
    ratios.update({f"{r['config']} N={r['N']} / a(all cores)": r["physics_steps_per_s"] / a_all for r in rows
                   if r is per_call or r["config"].startswith(("(d)", "(b) make_env,"))})
    ratios[f"b(N={n}) / a({n_substeps} steps a call)"] = b_big / per_call["physics_steps_per_s"]
    for r in rows:  # the closed loop against the per-call ceiling at its own N
        if r["config"] == "(d) env + B4LC (compiled)":
            ratios[f"d(N={r['N']}) / a(its states and controls, {n_substeps} steps a call)"] = (
                r["physics_steps_per_s"] / ceilings[r["N"]]["physics_steps_per_s"])
    interleaved = [] if args.no_policy or args.rounds < 1 else [
        interleaved_ratio(args.task, n_pol, args.steps, args.seed, args.repeats, args.rounds, args.threads)
        for n_pol in args.policy_sizes]
    for r in interleaved:
        ratios[f"d(N={r['N']}) / a(its states and controls, {n_substeps} steps a call), median of "
               f"{r['rounds']} interleaved rounds"] = r["median"]
    print(markdown(rows, a_all))
    for k, v in ratios.items():
        print(f"{k}: {v:.2f}")
    for r in interleaved:
        print(f"d/a at N={r['N']}, {r['rounds']} interleaved rounds: median {r['median']:.2f}, "
              f"range {r['min']:.2f}-{r['max']:.2f}")
    print("Fallen robots at the end of each row:", ", ".join(
        f"{r['config']} N={r['N']}: {r['fallen']}" for r in rows))
    if args.output:
        with open(args.output, "w") as f:
            json.dump({"args": vars(args), "rows": rows, "ratios": ratios, "interleaved": interleaved},
                      f, indent=2)


if __name__ == "__main__":
    main()
