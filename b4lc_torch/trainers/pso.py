"""PSO trainer for the six motor-pattern parameters (paper Sections III-B/C, V-A, Fig. 6).

Three parts, kept apart as in EvoTorch:

* **problem** -- :class:`MotorPatternProblem`: evaluates a population ``[N, 6]`` of
  ``[T_a1, T_a2, A_a, T_h1, T_h2, A_h]`` on N robots of one batched env (particles = env batch),
  flat ground (task ``walk``), CFV off; an episode ends at ``steps`` walking steps (success) or
  on a fall (Section V-A), or at ``time_limit`` s as a safety net. The particle positions reach
  the controller as the per-robot input ``("b4lc", "motor_params")`` ``[N, 6]``, set once on the
  reset tensordict: ``step_mdp`` carries it from step to step (it is neither an env output nor
  a ``"next"`` entry, so it stays at the root). Fitness: :func:`b4lc_torch.metrics.pso_fitness.fitness`
  (Eqs. (5)-(9)).
* **searcher** -- :class:`~b4lc_torch.optim.ParticleSwarm` (ask / tell), inertia
  :class:`~b4lc_torch.optim.SwitchInertia` (global search, then local search from
  ``switch_iteration`` on, Section V-A).
* **logger** -- :class:`~b4lc_torch.trainers.base.RunLogger`: one row per iteration (best so
  far, mean / min / max of the iteration, ...) to ``pso.csv`` and a TorchRL logger, plus a tqdm
  bar showing the best fitness.

Settings: :class:`~b4lc_torch.trainers.settings.PSOSettings` (defaults: the paper's protocol).
Every iteration ends with an atomic checkpoint (``checkpoint.pt``, plain ``torch.load``-able);
iteration ``t`` evaluates on an env seeded from ``(seed, t)`` alone, so ``resume=true`` ends with
exactly the swarm of an uninterrupted run. At the end the best parameters are written as a
controller preset (``optimized.yaml``: the base preset with ``motor_patterns.params`` replaced)
and Fig. 6 is drawn (``fig6_pso.png``).
"""
from __future__ import annotations

import functools
import logging
import math
import time
from pathlib import Path
from typing import Any

import torch
from tensordict import TensorDict

from b4lc_torch.control.controller import B4LC
from b4lc_torch.control.motor_patterns import PARAM_NAMES
from b4lc_torch.control.presets import preset_reference, write_preset
from b4lc_torch.metrics.summary import episode_walk_violations
from b4lc_torch.rollout import rollout_batch
from b4lc_torch.optim.pso import PAPER_BOUNDS, ParticleSwarm, SwitchInertia
from b4lc_torch.trainers.base import Trainer, episode_seed
from b4lc_torch.trainers.settings import PSOSettings
from b4lc_torch.workers import default_threads, make_workers

log = logging.getLogger("b4lc_torch.train")

__all__ = ["PAPER_BOUNDS", "PSOSettings", "MotorPatternProblem", "PSOTrainer", "run_pso"]

VALIDATION_STREAM = 1  # episode_seed stream of the final validation (iterations use stream 0)
PSO_COLUMNS = (["iteration", "best_so_far", "mean", "min", "max", "std", "iteration_best",
                "n_finite", "inertia", "mean_walking_steps", "max_walking_steps", "fell",
                "mean_f1", "mean_f2", "mean_f3", "mean_f4", "mean_f5", "mean_f6", "mean_f7", "control_steps",
                "seconds"]
               + [f"best_{n}" for n in PARAM_NAMES])


# ---------------------------------------------------------------------------- problem
class MotorPatternProblem:
    """Robot evaluation of motor-pattern parameter sets (Section V-A).

    Args:
        controller_config: the base B4LC preset dict (its ``motor_patterns.params`` are
            overridden per robot); CFV is switched off.
        steps: walking steps that end an episode as a success (30 in the paper).
        time_limit: seconds after which an episode is cut (safety net; the fitness uses the
            steps up to it).
        weights: ``(k1, k2, k3, k4)`` of Eq. (5), optionally ``k5`` (effort term) and ``k6``
            (mean-speed term; :func:`~b4lc_torch.metrics.pso_fitness.fitness_terms`).
        gait_weight: ``k7`` of the gait term, not in the paper (0: off): ``- k7 f7`` with ``f7``
            the episode's :func:`~b4lc_torch.metrics.gait.walk_violation`, so that the swarm keeps
            the base preset's walk (fitness (5)-(9) alone lets it trade the gait for torque).
        v_ref: reference speed of Eq. (8).
        num_threads: env stepping threads (default: all cores).
        compile: ``torch.compile`` the controller (see :class:`~b4lc_torch.control.B4LC`).
        episodes: episodes per particle (different initial-state noise); the fitness terms are
            their means. 1 is the paper's protocol; more keeps a lucky episode from becoming
            the swarm's best.
        workers: processes the robots are split over (1 with the ``local`` backend: this
            process). Each worker steps its share on ``num_threads`` threads (default: the cores
            shared out; one per Ray actor).
        backend: ``local`` (a process pool here) or ``ray`` (Ray actors, of a local Ray or of
            the cluster at ``ray_address``): :func:`~b4lc_torch.workers.make_workers`.
    """

    def __init__(self, controller_config: dict, *, steps: int, time_limit: float,
                 weights: tuple[float, ...], v_ref: float, num_threads: int | None = None,
                 task: str = "walk", compile: bool = False, episodes: int = 1, workers: int = 1,
                 backend: str = "local", ray_address: str | None = None, gait_weight: float = 0.0):
        from b4lc_torch.metrics import FITNESS_KEYS, GAIT_REPORT_KEYS, fitness  # fails here, before any simulation

        self._fitness, self.gait_weight = fitness, float(gait_weight)
        self._keys = FITNESS_KEYS + (GAIT_REPORT_KEYS if self.gait_weight else ())
        self.config = controller_config
        self.steps, self.time_limit, self.weights, self.v_ref = steps, time_limit, weights, v_ref
        self.num_threads, self.task, self.episodes = num_threads, task, int(episodes)
        self.dt = float(controller_config["control_timestep"])
        self.workers = make_workers(functools.partial(
            MotorPatternProblem, controller_config, steps=steps, time_limit=time_limit,
            weights=weights, v_ref=v_ref, num_threads=num_threads or default_threads(workers, backend),
            task=task, compile=compile, gait_weight=gait_weight),
            workers, backend, ray_address, setting="trainer.workers")
        if self.workers is None:
            self.policy = B4LC(controller_config, cfv=None, compile=compile)

    def evaluate(self, positions: torch.Tensor, seed: int) -> TensorDict:
        """Fitness of each row of ``positions`` ``[N, 6]`` on N robots of an env seeded with
        ``seed``: the :func:`~b4lc_torch.metrics.pso_fitness.fitness` TensorDict ``[N]`` (``"fitness"``,
        ``f1``..``f4``, ``walking_steps``, ``fell``, ...) plus ``"control_steps"``. With
        ``episodes`` m > 1, particle p runs robots ``p*m .. p*m+m-1`` and every entry is the
        mean over its m episodes (``fell``: the fraction that fell)."""
        n, m = positions.shape[0], self.episodes
        params = positions.detach().to(torch.float32).repeat_interleave(m, dim=0)
        if self.workers is None:
            out = self.robot_fitness(seed, len(params), params=params)
        else:
            out = self.workers.run("robot_fitness", seed, len(params), params=params)
        control_steps = int(out["control_steps"].max())
        del out["control_steps"]
        if m > 1:
            out = out.apply(lambda x: x.to(torch.float64).view(n, m, *x.shape[1:]).nanmean(1),
                            batch_size=[n])
        out.set("control_steps", torch.full((n,), control_steps, dtype=torch.int64))
        return out

    def robot_fitness(self, seed: int, n: int, params: torch.Tensor) -> TensorDict:
        """Eqs. (5)-(9) of ``n`` robots in one env seeded ``seed``, robot i with the motor
        parameters ``params[i]``; ``"control_steps"``: the env's control steps."""
        rollout = rollout_batch(self.policy, self.task, n, seed, time_limit=self.time_limit,
                                step_limit=self.steps, num_threads=self.num_threads,
                                inputs={("b4lc", "motor_params"): params}, keys=self._keys)
        out = self._fitness(rollout, *self.weights, v_ref=self.v_ref)
        f7 = torch.full((n,), math.nan, dtype=out["fitness"].dtype)
        if self.gait_weight:
            f7 = episode_walk_violations(rollout, steps=self.steps, v_ref=self.v_ref).to(f7.dtype)
            out.set("fitness", out["fitness"] - self.gait_weight * f7)
        out.set("f7", f7)
        out.set("control_steps", torch.full((n,), rollout.shape[1], dtype=torch.int64))
        return out

    def close(self) -> None:
        if self.workers is not None:
            self.workers.close()


# ---------------------------------------------------------------------------- trainer
def _stats(f: torch.Tensor) -> dict[str, float]:
    fin = f[torch.isfinite(f)]
    if fin.numel() == 0:
        nan = float("nan")
        return {"mean": nan, "min": nan, "max": nan, "std": nan, "n_finite": 0}
    return {"mean": float(fin.mean()), "min": float(fin.min()), "max": float(fin.max()),
            "std": float(fin.std(unbiased=False)), "n_finite": int(fin.numel())}


def _worst_if_nonfinite(f: torch.Tensor) -> torch.Tensor:
    """``f`` with NaN / inf fitness (diverged episodes) as ``-inf``: never the best."""
    return torch.where(torch.isfinite(f), f, torch.full_like(f, -math.inf))


def _nanmean(x: torch.Tensor) -> float:
    x = x.to(torch.float64)
    return float(x[torch.isfinite(x)].mean()) if torch.isfinite(x).any() else float("nan")


class PSOTrainer(Trainer):
    """PSO over the motor patterns: problem + ParticleSwarm + RunLogger (see module docs)."""

    kind = "pso"
    settings_class = PSOSettings
    tables = {"pso": PSO_COLUMNS}

    def build(self, ck: dict | None) -> None:
        s = self.settings
        self.base_config = self.load_controller(preset_reference(s.base_controller), ck)
        self.inertia = SwitchInertia(s.w_global, s.w_local, s.switch_iteration)
        self.searcher = ParticleSwarm(
            s.bounds.lower, s.bounds.upper, n_particles=s.n_particles, c1=s.c1, c2=s.c2, inertia=self.inertia,
            bound_handling=s.bound_handling, vmax_fraction=s.vmax_fraction, seed=self.seed)
        self.problem = MotorPatternProblem(self.base_config, steps=s.steps, time_limit=s.time_limit,
                                           weights=(s.k1, s.k2, s.k3, s.k4, s.k5, s.k6), v_ref=s.v_ref,
                                           gait_weight=s.k7, num_threads=s.num_threads, compile=self.run.compile,
                                           episodes=s.episodes_per_particle, workers=s.workers,
                                           backend=s.backend, ray_address=self.run.ray.address)
        if ck is not None:
            self.searcher.load_state_dict(ck["searcher"])

    @property
    def iteration(self) -> int:
        return self.searcher.iteration

    progress_total = property(lambda self: self.settings.iterations)

    def done(self) -> bool:
        return self.searcher.iteration >= self.settings.iterations

    def step(self) -> dict[str, Any]:
        """One iteration: ask, evaluate, tell, log. Returns the logged row."""
        s, it = self.settings, self.searcher.iteration
        t0 = time.perf_counter()
        inertia = self.inertia(it)  # the omega this tell() uses
        positions = self.searcher.ask()
        result = self.problem.evaluate(positions, episode_seed(self.seed, it, s.n_particles * s.episodes_per_particle))
        f = result["fitness"].to(torch.float64)
        self.searcher.tell(f)
        best = self.searcher.best_position.tolist()
        row = {"iteration": it, "best_so_far": float(self.searcher.best_fitness), **_stats(f),
               "iteration_best": float(_worst_if_nonfinite(f).max()), "inertia": float(inertia),
               "mean_walking_steps": _nanmean(result["walking_steps"]),
               "max_walking_steps": float(result["walking_steps"].max()),
               "fell": int(result["fell"].sum()),
               **{f"mean_{k}": _nanmean(result[k]) for k in ("f1", "f2", "f3", "f4", "f5", "f6", "f7")},
               "control_steps": int(result["control_steps"][0]),
               "seconds": time.perf_counter() - t0,
               **{f"best_{n}": v for n, v in zip(PARAM_NAMES, best)}}
        self.logger.log("pso", row, step=it)
        return row

    def postfix(self, row: dict[str, Any]) -> dict[str, str]:
        return {"best": f"{row['best_so_far']:.4g}", "mean": f"{row['mean']:.4g}"}

    def trainer_state(self) -> dict[str, Any]:
        return {"searcher": self.searcher.state_dict(), "best_position": self.searcher.best_position,
                "best_fitness": self.searcher.best_fitness, "param_names": list(PARAM_NAMES)}

    def validate(self) -> tuple[torch.Tensor, dict[str, Any]]:
        """Final validation (``final_validation`` V > 0): every personal best and the global best
        run V more times (``V x episodes_per_particle`` episodes each, own seed stream); returns
        the candidate with the best mean fitness and a summary. The global best is the maximum
        over thousands of noisy evaluations, often a lucky one; this picks by fresh episodes."""
        v, swarm = self.settings.final_validation, self.searcher.swarm
        candidates = torch.cat([swarm["best_position"], self.searcher.best_position[None]])
        n = len(candidates)
        robots = n * v * self.settings.episodes_per_particle
        out = self.problem.evaluate(candidates.repeat_interleave(v, dim=0),
                                    episode_seed(self.seed, self.searcher.iteration, robots, VALIDATION_STREAM))
        f = out["fitness"].to(torch.float64).view(n, v)
        mean = _worst_if_nonfinite(f).mean(1)
        k = int(mean.argmax())
        summary = {"candidate": k, "is_global_best": k == n - 1, "mean_fitness": float(mean[k]),
                   "global_best_mean_fitness": float(mean[-1]), "fell": float(out["fell"].view(n, v)[k].float().mean())}
        log.info("final validation (%d x %d episodes per candidate): candidate %d, mean fitness %.4g "
                 "(global best: %.4g)", v, self.settings.episodes_per_particle, k, mean[k], mean[-1])
        return candidates[k], summary

    def finish(self) -> dict[str, Any]:
        from b4lc_torch.plots import plot_pso

        best, validation = self.searcher.best_position, None
        header = (f"PSO run {self.run_dir} (seed {self.seed}): best fitness "
                  f"{float(self.searcher.best_fitness):.6g} after {self.searcher.iteration} iterations")
        if self.settings.final_validation:
            best, validation = self.validate()
            header += (f"\nfinal validation: candidate {validation['candidate']}, mean fitness "
                       f"{validation['mean_fitness']:.6g} (global best {validation['global_best_mean_fitness']:.6g})")
        preset = self.run_dir / "optimized.yaml"
        values = {"motor_patterns.params": best.tolist()}
        write_preset(self.base_controller, preset, values, header=header)
        if self.settings.export_preset:
            write_preset(self.base_controller, Path(self.settings.export_preset), values,
                         header=f"exported from {preset}")
            log.info("exported the optimized preset to %s", self.settings.export_preset)
        fig = plot_pso(self.logger.path("pso"), self.run_dir / "fig6_pso.png")
        log.info("PSO done: global best fitness %.6g; exported %s%s -> %s, %s",
                 float(self.searcher.best_fitness), [round(x, 4) for x in best.tolist()],
                 " (validated)" if validation else "", preset, fig)
        return {"best_position": best, "best_fitness": self.searcher.best_fitness, "preset": preset,
                "validation": validation,
                "figure": fig, "checkpoint": self.checkpoint_path, "csv": self.logger.path("pso")}


def run_pso(cfg: Any) -> dict[str, Any]:
    """Build a :class:`PSOTrainer` from ``cfg`` and train it."""
    return PSOTrainer(cfg).train()
