"""EM-RL trainer for the learned CFV reflexes (paper Sections IV, V-B, Fig. 7).

* **policy** -- a :class:`~b4lc_torch.modules.CFVNetwork` (Eq. (10), RBF features of the
  per-leg state) plugged into the controller's ``cfv`` slot through
  :class:`~b4lc_torch.checkpoints.CFVSlot`; the slot holds per-robot parameters ``[K, F]`` so the
  K exploratory episodes ``theta_k`` of one update run side by side in one batched env (the
  network's batched-theta forward). ``K = 1`` is the paper's protocol. ``terrains`` M > 1 runs
  each ``theta_k`` on M terrains and learns from its mean return (less noise in the best-sigma
  ranking; M = 1: the paper).
* **problem** -- :class:`ReflexProblem`: episodes on task ``rough`` (flat start, then
  structures up to ``max_height`` = 4 cm), a fresh terrain per episode drawn from the run seed
  (the env of update ``u`` is seeded from ``(seed, u)``), ending on a fall or at ``steps``
  walking steps (30), with ``time_limit`` as a safety net. Return
  ``R = sum_t exp(-k |dXcom_t|)`` over the 25 ms samples (Eqs. (11), (14)):
  :func:`b4lc_torch.fitness.xcom_return`.
* **learner** -- :class:`~b4lc_torch.objectives.EMRLLoss`: ``explore(K)``, ``add_episodes``,
  ``update()`` (Eq. (12) with the best-sigma importance sampler of Eq. (13)).
* **logger** -- one CSV row per episode (``emrl_episodes.csv``: return, steps, exploration
  scale, ...), one per evaluation of the current mean policy (``emrl_eval.csv``, before the
  first update and every ``eval_every`` updates, the same terrains each time, own seed stream, no
  effect on training), mirrored to a TorchRL logger;
  tqdm bar.

Every update ends with an atomic checkpoint (``checkpoint.pt``): the loss state (theta, episode
memory, exploration RNG and scale) plus the CFV layout -- ``load_cfv_checkpoint(path)`` rebuilds
the learned reflex from it. ``resume=true`` reproduces an uninterrupted run exactly. At the end
Fig. 7 is drawn (``fig7_emrl.png``).
"""
from __future__ import annotations

import functools
import logging
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch
from tensordict import TensorDict

from b4lc_torch.checkpoints import save_checkpoint
from b4lc_torch.control.reflexes.cfv import CFVSlot, cfv_layout, load_cfv_checkpoint
from b4lc_torch.control.controller import B4LC
from b4lc_torch.control.presets import load_config, preset_names
from b4lc_torch.rollout import rollout_batch
from b4lc_torch.modules.cfv import CFVNetwork, RBFBasis
from b4lc_torch.objectives.emrl import EMRLLoss
from b4lc_torch.trainers.base import (
    CHECKPOINT_NAME,
    ConfigError,
    RunLogger,
    check_choice,
    check_float,
    check_floats,
    check_int,
    check_keys,
    episode_seed,
    make_progress,
    resolve_preset,
    open_run,
)
from b4lc_torch.workers import BACKENDS, default_threads, make_workers
from suites import terrain

log = logging.getLogger("b4lc_torch.train")

__all__ = ["EMRL_KEYS", "EMRLSettings", "ReflexProblem", "EMRLTrainer", "CFVSlot",
           "load_cfv_checkpoint", "resolve_base_controller", "run_emrl"]

EMRL_KEYS = ("name", "episodes", "K", "num_best", "explore_scale", "decay", "min_scale",
             "max_episodes", "memory_updates", "reward_gain", "return_per", "rbf", "output_scale", "max_torque",
             "init_std", "max_height", "steps", "time_limit", "base_controller", "eval_every",
             "eval_episodes", "plot_group", "num_threads", "converge_tol", "converge_patience",
             "common_terrain", "relative_to", "workers", "backend", "terrains", "density",
             "placement_scale", "max_placement", "clearance_scale", "max_clearance", "hip_clearance_scale",
             "max_hip_clearance")
EMRL_MUTABLE = ("episodes", "eval_every", "eval_episodes", "plot_group", "num_threads",
                "converge_tol", "converge_patience", "workers", "backend")
#: ``trainer.relative_to``: the reference of a common-terrain return.
RELATIVE_TO = ("mean_policy", "explorations")
#: ``trainer.return_per``: the fitness function of an episode's return, Eq. (11) summed over the 25 ms
#: samples (time) or per walking step (step, beyond the paper).
RETURN_PER = {"time": "xcom_return", "step": "xcom_return_per_step"}
RBF_KEYS = ("centers_per_dim", "low", "high", "width_factor")
EPISODE_COLUMNS = ("update", "episode", "k", "return", "raw_return", "walking_steps", "fell",
                   "episode_steps", "episode_seconds", "explore_scale", "theta_norm", "update_delta_inf",
                   "return_selected_mean", "memory_best_return", "seconds")
EVAL_COLUMNS = ("update", "episodes", "return", "return_min", "return_max", "walking_steps", "fell",
                "theta_norm")
#: Seed streams of :func:`episode_seed`: training episodes and mean-policy evaluations.
TRAIN_STREAM, EVAL_STREAM = 1, 2


def resolve_base_controller(name: str) -> str | Path:
    """``optimized`` falls back to ``hand_tuned`` (with a log line) when that preset does not
    exist (no PSO result exported to ``b4lc_torch/presets/optimized.yaml``)."""
    if name == "optimized" and name not in preset_names():
        log.info("base controller: no optimized preset (export a PSO result with "
                 "trainer.export_preset=b4lc_torch/presets/optimized.yaml); falling back to hand_tuned")
        name = "hand_tuned"
    return resolve_preset(name)


def _swing_output(t: Mapping[str, Any], scale_key: str, limit_key: str, previous_key: str,
                  previous: float | None, ordinal: str) -> tuple[float | None, float | None]:
    """``(scale, clamp)`` of a further CFV output (rad per unit of its ``theta^T Phi``); the outputs
    are ankle, placement, knee clearance, thigh clearance, in this order, so each needs the one
    before it. The clamp is read when ``trainer.max_torque`` clamps the outputs."""
    scale = check_float(t, scale_key, gt=0.0, none_ok=True)
    if scale is None:
        return None, None
    if previous is None:
        raise ConfigError(f"trainer.{scale_key}: needs trainer.{previous_key} (the {ordinal} output "
                          "comes after it)")
    return scale, check_float(t, limit_key, gt=0.0) if t.get("max_torque") is not None else None


@dataclass(frozen=True)
class EMRLSettings:
    """Validated EM-RL trainer settings (``configs/trainer/emrl.yaml``)."""

    episodes: int
    K: int
    num_best: int
    explore_scale: float
    decay: float
    min_scale: float
    max_episodes: int | None
    memory_updates: int | None
    reward_gain: float
    centers_per_dim: tuple[int, ...]
    low: tuple[float, ...]
    high: tuple[float, ...]
    width_factor: float
    output_scale: float
    max_torque: float | None
    init_std: float
    max_height: float
    steps: int
    time_limit: float
    base_controller: str | Path
    eval_every: int
    eval_episodes: int
    plot_group: int | None
    num_threads: int | None
    converge_tol: float | None = None
    converge_patience: int = 20
    common_terrain: bool = False
    relative_to: str = "mean_policy"
    workers: int = 1
    backend: str = "local"
    terrains: int = 1
    density: float = terrain.DENSITY
    placement_scale: float | None = None
    max_placement: float | None = None
    clearance_scale: float | None = None
    max_clearance: float | None = None
    hip_clearance_scale: float | None = None
    max_hip_clearance: float | None = None
    return_per: str = "time"

    @property
    def n_outputs(self) -> int:
        """1: the paper's ankle-only CFV; 2: ankle and swing foot placement; 3: and swing knee
        flexion (foot clearance); 4: and swing thigh flexion."""
        return 1 + sum(v is not None for v in (self.placement_scale, self.clearance_scale, self.hip_clearance_scale))

    def network(self, seed: int) -> CFVNetwork:
        """The CFV network these settings describe, ``theta`` drawn with ``seed``."""
        scale = (self.output_scale, self.placement_scale, self.clearance_scale,
                 self.hip_clearance_scale)[:self.n_outputs]
        limit = None
        if self.max_torque is not None:
            limit = (self.max_torque, self.max_placement, self.max_clearance, self.max_hip_clearance)[:self.n_outputs]
        return CFVNetwork(RBFBasis(self.centers_per_dim, self.low, self.high, self.width_factor),
                          output_scale=scale, max_torque=limit, init_std=self.init_std, seed=seed,
                          n_outputs=self.n_outputs)

    @property
    def updates(self) -> int:
        return self.episodes // self.K

    @classmethod
    def from_config(cls, t: Mapping[str, Any]) -> EMRLSettings:
        check_keys(t, EMRL_KEYS)
        optional = ("max_episodes", "memory_updates", "plot_group", "num_threads", "max_torque",
                    "converge_tol", "converge_patience", "common_terrain", "relative_to", "workers",
                    "backend", "terrains", "density", "placement_scale", "max_placement", "clearance_scale",
                    "max_clearance", "hip_clearance_scale", "max_hip_clearance", "return_per")
        if not isinstance(t.get("common_terrain", False), bool):
            raise ConfigError(f"trainer.common_terrain: must be true or false, got {t['common_terrain']!r}")
        relative_to = t.get("relative_to") or "mean_policy"
        if relative_to not in RELATIVE_TO:
            raise ConfigError(f"trainer.relative_to: must be one of {list(RELATIVE_TO)}, got {relative_to!r}")
        missing = [k for k in EMRL_KEYS if k not in t and k not in optional]
        if missing:
            raise ConfigError(f"trainer.{missing[0]}: missing setting")
        K = check_int(t, "K", ge=1)
        episodes = check_int(t, "episodes", ge=1)
        if episodes % K:
            raise ConfigError(f"trainer.episodes: must be a multiple of trainer.K={K}, got {episodes}")
        num_best = check_int(t, "num_best", ge=1)
        max_episodes = None
        if t.get("max_episodes") is not None:
            max_episodes = check_int(t, "max_episodes", ge=num_best)
        workers = 1 if t.get("workers") is None else check_int(t, "workers", ge=1)
        terrains = 1 if t.get("terrains") is None else check_int(t, "terrains", ge=1)
        placement_scale = check_float(t, "placement_scale", gt=0.0, none_ok=True)
        max_placement = None
        if placement_scale is not None and t.get("max_torque") is not None:
            max_placement = check_float(t, "max_placement", gt=0.0)
        clearance_scale, max_clearance = _swing_output(t, "clearance_scale", "max_clearance",
                                                       "placement_scale", placement_scale, "third")
        hip_clearance_scale, max_hip_clearance = _swing_output(t, "hip_clearance_scale", "max_hip_clearance",
                                                               "clearance_scale", clearance_scale, "fourth")
        return cls(
            placement_scale=placement_scale, max_placement=max_placement,
            clearance_scale=clearance_scale, max_clearance=max_clearance,
            hip_clearance_scale=hip_clearance_scale, max_hip_clearance=max_hip_clearance,
            return_per=check_choice(t, "return_per", tuple(RETURN_PER)) if t.get("return_per") is not None else "time",
            episodes=episodes, K=K, num_best=num_best,
            explore_scale=check_float(t, "explore_scale", gt=0.0),
            decay=check_float(t, "decay", gt=0.0, le=1.0), min_scale=check_float(t, "min_scale", gt=0.0),
            max_episodes=max_episodes,
            converge_tol=check_float(t, "converge_tol", gt=0.0, none_ok=True) if "converge_tol" in t else None,
            converge_patience=check_int(t, "converge_patience", ge=1) if "converge_patience" in t else 20,
            common_terrain=bool(t.get("common_terrain", False)), relative_to=relative_to,
            workers=workers, terrains=terrains,
            backend=check_choice(t, "backend", BACKENDS) if t.get("backend") is not None else "local",
            memory_updates=None if t.get("memory_updates") is None else check_int(t, "memory_updates", ge=1),
            **cfv_task_settings(t, max_torque_optional=True))


def cfv_task_settings(t: Mapping[str, Any], max_torque_optional: bool) -> dict[str, Any]:
    """The checked settings every CFV trainer (EM-RL, PPO) shares: the CFV network (``rbf``,
    ``output_scale``, ``max_torque``, ``init_std``), reward (14)'s gain, the training ground and
    episodes, the base controller, evaluation and plotting."""
    centers, low, high, width = _check_rbf(t.get("rbf"))
    base = t.get("base_controller")
    if not isinstance(base, str) or not base:
        raise ConfigError(f"trainer.base_controller: must be a preset name or .yaml path, got {base!r}")
    return dict(
        reward_gain=check_float(t, "reward_gain", gt=0.0),
        centers_per_dim=centers, low=low, high=high, width_factor=width,
        output_scale=check_float(t, "output_scale", gt=0.0),
        max_torque=check_float(t, "max_torque", gt=0.0, none_ok=max_torque_optional),
        init_std=check_float(t, "init_std", ge=0.0), max_height=check_float(t, "max_height", ge=0.0),
        density=terrain.DENSITY if t.get("density") is None else check_float(t, "density", gt=0.0),
        steps=check_int(t, "steps", ge=1), time_limit=check_float(t, "time_limit", gt=0.0),
        base_controller=resolve_base_controller(base), eval_every=check_int(t, "eval_every", ge=0),
        eval_episodes=check_int(t, "eval_episodes", ge=1),
        **{k: (None if t.get(k) is None else check_int(t, k, ge=1)) for k in ("plot_group", "num_threads")})


def _check_rbf(rbf: Any) -> tuple[tuple[int, ...], tuple[float, ...], tuple[float, ...], float]:
    if not isinstance(rbf, Mapping):
        raise ConfigError(f"trainer.rbf: must be a mapping with {list(RBF_KEYS)}, got {rbf!r}")
    check_keys(rbf, RBF_KEYS, prefix="trainer.rbf")
    c = rbf.get("centers_per_dim")
    if (not isinstance(c, Sequence) or len(c) != 3
            or any(isinstance(n, bool) or not isinstance(n, int) or n < 1 for n in c)):
        raise ConfigError(f"trainer.rbf.centers_per_dim: must be 3 integers >= 1 (x1, x2, x3), got {c!r}")
    low = check_floats(rbf, "low", 3, prefix="trainer.rbf")
    high = check_floats(rbf, "high", 3, prefix="trainer.rbf")
    for d, (lo, hi) in enumerate(zip(low, high)):
        if not lo < hi:
            raise ConfigError(f"trainer.rbf.low: low[{d}]={lo} must be < high[{d}]={hi}")
    width = check_float(rbf, "width_factor", prefix="trainer.rbf", gt=0.0)
    return tuple(int(n) for n in c), tuple(low), tuple(high), width


# ---------------------------------------------------------------------------- problem
class ReflexProblem:
    """Rough-terrain episodes of the controller with a learned CFV slot (Section V-B).

    ``run(theta, seed)`` runs ``len(theta)`` robots, robot ``b`` with CFV parameters
    ``theta[b]`` (``theta=None``: ``n`` robots with the network's mean ``theta``). ``workers`` > 1
    (or ``backend="ray"``) splits the robots over that many processes or Ray actors
    (:func:`~b4lc_torch.workers.make_workers`), each stepping its share on ``num_threads``
    threads (default: the cores shared out; one per Ray actor).
    """

    def __init__(self, controller_config: dict, slot: CFVSlot, *, steps: int, time_limit: float,
                 max_height: float, reward_gain: float, num_threads: int | None = None,
                 compile: bool = False, workers: int = 1, density: float = terrain.DENSITY,
                 backend: str = "local", ray_address: str | None = None, return_per: str = "time"):
        from b4lc_torch import metrics as F

        returns = getattr(F, RETURN_PER[return_per])
        self._metrics, self._keys = (F.episode_mask, F.fell, F.walking_steps, returns), F.FITNESS_KEYS
        self.slot = slot
        self.dt = float(controller_config["control_timestep"])
        self.steps, self.time_limit, self.max_height, self.density = steps, time_limit, max_height, density
        self.reward_gain, self.num_threads = reward_gain, num_threads
        self.workers = make_workers(functools.partial(
            ReflexProblem, controller_config, slot, steps=steps, time_limit=time_limit,
            max_height=max_height, reward_gain=reward_gain, density=density,
            num_threads=num_threads or default_threads(workers, backend), compile=compile,
            return_per=return_per),
            workers, backend, ray_address, setting="trainer.workers")
        if self.workers is None:
            self.policy = B4LC(controller_config, cfv=slot, compile=compile)

    def run(self, theta: torch.Tensor | None, seed: int, n: int | None = None,
            terrain_seed: int | None = None) -> TensorDict:
        """TensorDict ``[n]``: ``return`` (Eq. (11)/(14)), ``walking_steps``, ``fell``,
        ``episode_steps`` (valid control steps), ``episode_seconds``. ``terrain_seed``: one
        terrain for all robots (their initial-state noise still differs), or a tensor ``[n]``
        of one terrain seed per robot."""
        n = theta.shape[0] if theta is not None else int(n or 1)
        if self.workers is None:
            return self.robot_episodes(seed, n, theta=theta, terrain_seed=terrain_seed)
        if theta is None:  # the workers' copies of the network do not follow its updates
            theta = self.slot.net.theta.detach()[None].repeat(n, 1)
        return self.workers.run("robot_episodes", seed, n, theta=theta, terrain_seed=terrain_seed)

    def robot_episodes(self, seed: int, n: int, theta: torch.Tensor | None = None,
                       terrain_seed: int | None = None) -> TensorDict:
        """:meth:`run` in this process: ``n`` robots of one env seeded ``seed``."""
        episode_mask, fell, walking_steps, xcom_return = self._metrics
        self.slot.set_episode_theta(theta)
        try:
            rollout = rollout_batch(self.policy, "rough", n, seed, time_limit=self.time_limit,
                                    step_limit=self.steps, terrain_seed=terrain_seed,
                                    max_height=self.max_height, density=self.density,
                                    num_threads=self.num_threads,
                                    keys=self._keys)
        finally:
            self.slot.set_episode_theta(None)
        ret = xcom_return(rollout, self.reward_gain).to(torch.float64)
        bad = ~torch.isfinite(ret)
        if bad.any():  # diverged physics: NaN dXcom. EM-RL needs finite, positive returns.
            log.warning("non-finite episode return(s) for robots %s: set to 1e-9", bad.nonzero().flatten().tolist())
            ret = torch.where(bad, torch.full_like(ret, 1e-9), ret)
        steps = episode_mask(rollout).sum(1)
        return TensorDict({"return": ret, "walking_steps": walking_steps(rollout), "fell": fell(rollout),
                           "episode_steps": steps, "episode_seconds": steps.to(torch.float64) * self.dt},
                          batch_size=[n])

    def close(self) -> None:
        if self.workers is not None:
            self.workers.close()


# ---------------------------------------------------------------------------- trainer
def mean_policy_row(problem: ReflexProblem, seed: int, n: int, theta: torch.Tensor) -> dict[str, float]:
    """A row of the mean-policy evaluation log (``EVAL_COLUMNS`` but ``update`` and ``episodes``):
    Eq. (11)'s return of the current theta on ``n`` robots, always the same terrains of the run
    ``seed`` (own seed stream), so that the learning curve follows theta, not the terrains' luck."""
    res = problem.run(None, episode_seed(seed, 0, n, EVAL_STREAM), n=n)
    r = res["return"]
    return {"return": float(r.mean()), "return_min": float(r.min()), "return_max": float(r.max()),
            "walking_steps": float(res["walking_steps"].float().mean()), "fell": int(res["fell"].sum()),
            "theta_norm": float(theta.detach().norm())}


class EMRLTrainer:
    """EM-RL of the CFV reflexes: ReflexProblem + EMRLLoss + RunLogger (see module docs).

    ``cfg``: the full training config (``configs/train.yaml`` with ``trainer=emrl``). All
    settings are checked here, before any simulation runs.
    """

    kind = "emrl"

    def __init__(self, cfg: Any):
        self.run, trainer, self.seed, self.run_dir, ck = open_run(cfg, EMRL_KEYS, "emrl", EMRL_MUTABLE)
        self.settings = s = EMRLSettings.from_config(trainer)
        self.trainer_cfg = trainer
        resume_from = None if ck is None else ck["resumed_from"]
        if ck is not None:
            self.base_config = ck["controller_config"]
            log.info("resuming with the checkpointed controller preset (%s)", ck["base_controller"])
        else:
            self.base_config = load_config(s.base_controller)
        self.base_controller = str(ck["base_controller"] if ck is not None else s.base_controller)
        self.net = s.network(self.seed)
        self.slot = CFVSlot(self.net)
        self.loss = EMRLLoss(self.net, num_best=s.num_best, explore_scale=s.explore_scale,
                             explore_decay=s.decay, min_scale=s.min_scale, max_episodes=s.max_episodes,
                             memory_updates=s.memory_updates, seed=self.seed)
        self.problem = ReflexProblem(self.base_config, self.slot, steps=s.steps, time_limit=s.time_limit,
                                     max_height=s.max_height, density=s.density, reward_gain=s.reward_gain,
                                     num_threads=s.num_threads, compile=self.run["compile"],
                                     workers=s.workers, backend=s.backend,
                                     ray_address=self.run["ray"]["address"], return_per=s.return_per)
        history = None
        if ck is not None:
            self.loss.load_state_dict(ck["loss"])
            history = ck["history"]
            log.info("resuming EM-RL from %s after %d updates", resume_from, self.loss.update_count)
        self.logger = RunLogger(self.run_dir, {"emrl_episodes": EPISODE_COLUMNS, "emrl_eval": EVAL_COLUMNS},
                                logger_type=self.run["logger"], exp_name="emrl", history=history)

    @property
    def updates_done(self) -> int:
        return self.loss.update_count

    @property
    def checkpoint_path(self) -> Path:
        return self.run_dir / CHECKPOINT_NAME

    def config_dict(self) -> dict:
        return {**self.run, "trainer": self.trainer_cfg}

    def step(self) -> dict[str, Any]:
        """One update: explore K theta_k, run the K episodes, store them, update theta (Eq. 12),
        log, maybe evaluate the mean policy, checkpoint. Returns a summary."""
        s, u = self.settings, self.updates_done
        if u == 0 and s.eval_every:
            self.evaluate(-1)  # theta_0, the start of Fig. 7's mean-policy curve
        t0 = time.perf_counter()
        scale = float(self.loss.explore_scale)
        theta_k = self.loss.explore(s.K)
        res = self.run_explorations(theta_k, u)
        self.loss.add_episodes(theta_k, res["return"])
        diag = self.loss.update()
        seconds = time.perf_counter() - t0
        best_mem = float(self.loss.memory["episode_return"].max())
        for k in range(s.K):
            self.logger.log("emrl_episodes", {
                "update": u, "episode": u * s.K + k, "k": k, "return": float(res["return"][k]),
                "raw_return": float(res["raw_return"][k]),
                "walking_steps": float(res["walking_steps"][k]), "fell": float(res["fell"][k]),
                "episode_steps": float(res["episode_steps"][k]),
                "episode_seconds": float(res["episode_seconds"][k]), "explore_scale": scale,
                "theta_norm": float(theta_k[k].norm()), "update_delta_inf": float(diag["delta_inf"]),
                "return_selected_mean": float(diag["return_selected_mean"]),
                "memory_best_return": best_mem, "seconds": seconds}, step=u * s.K + k)
        out = {"update": u, "return_mean": float(res["return"].mean()), "best_return": best_mem,
               "explore_scale": scale}
        if s.eval_every and (u + 1) % s.eval_every == 0:
            out["eval_return"] = self.evaluate(u)
        self.save_checkpoint()
        return out

    def run_explorations(self, theta_k: torch.Tensor, u: int) -> TensorDict:
        """The episodes of update ``u``: each ``theta_k`` on ``terrains`` M terrains (robot
        ``k*M + j`` runs ``theta_k`` on terrain j), every entry the mean over its M episodes
        (``fell``: the fraction that fell; ``raw_return``: Eq. (11) before any common-terrain
        normalisation, which ``return``, the EM-RL input, may hold). M = 1 is the paper's one
        episode per exploration."""
        s = self.settings
        m, k = s.terrains, theta_k.shape[0]
        if s.common_terrain:
            # The K explorations (and, relative_to=mean_policy, the mean policy) on the same M
            # terrains; each return is taken relative to the mean policy's on that terrain, or to
            # the mean over the K explorations, so that the best-sigma memory ranks policies, not
            # how kind each episode's terrain was. The mean over K is the steadier reference: a
            # single run of the mean policy that falls early inflates every ratio of its update.
            with_mean = s.relative_to == "mean_policy"
            runs = k + 1 if with_mean else k
            seed = episode_seed(self.seed, u, runs * m, TRAIN_STREAM)
            theta = theta_k
            if with_mean:
                theta = torch.cat([theta_k, self.net.theta.detach()[None].to(theta_k.dtype)])
            res = self.problem.run(theta.repeat_interleave(m, 0), seed,
                                   terrain_seed=(seed + torch.arange(m)).repeat(runs))
            res = res.reshape(runs, m)
            ret, res = res["return"], res[:k]
            reference = ret[-1] if with_mean else ret.mean(0)
            res.set("raw_return", ret[:k])
            res.set("return", ret[:k] / reference)
        else:
            res = self.problem.run(theta_k.repeat_interleave(m, 0),
                                   episode_seed(self.seed, u, k * m, TRAIN_STREAM)).reshape(k, m)
            res.set("raw_return", res["return"].clone())
        return res.apply(lambda x: x.to(torch.float64).mean(1), batch_size=[k])

    def evaluate(self, u: int) -> float:
        """Mean-policy return after update ``u`` (-1: theta_0), :func:`mean_policy_row`."""
        s = self.settings
        row = mean_policy_row(self.problem, self.seed, s.eval_episodes, self.net.theta)
        self.logger.log("emrl_eval", {"update": u, "episodes": (u + 1) * s.K, **row}, step=u + 1)
        return row["return"]

    def state_dict(self) -> dict[str, Any]:
        return {"config": self.config_dict(), "iteration": self.updates_done,
                "loss": dict(self.loss.state_dict()), "cfv": cfv_layout(self.net),
                "history": self.logger.state_dict(), "controller_config": self.base_config,
                "base_controller": self.base_controller}

    def save_checkpoint(self) -> Path:
        return save_checkpoint(self.checkpoint_path, self.kind, self.state_dict())

    def converged(self) -> bool:
        """Algorithm 1's stop, ``theta_{e+1} = theta_e``: the last ``converge_patience`` updates
        each moved theta by less than ``converge_tol`` (max-norm); never without a tolerance."""
        s = self.settings
        return s.converge_tol is not None and self.loss.converged(s.converge_tol, s.converge_patience)

    def train(self) -> dict[str, Any]:
        """Run the remaining updates (or until :meth:`converged`), then draw Fig. 7."""
        s = self.settings
        bar = make_progress(s.updates, min(self.updates_done, s.updates), "emrl", self.run["progress"])
        try:
            while self.updates_done < s.updates and not self.converged():
                out = self.step()
                bar.update(1)
                bar.set_postfix(R=f"{out['return_mean']:.4g}", best=f"{out['best_return']:.4g}",
                                scale=f"{out['explore_scale']:.3g}")
        finally:
            bar.close()
            self.logger.close()
            self.problem.close()
        return self.finish()

    def finish(self) -> dict[str, Any]:
        from b4lc_torch.plots import mean_policy_summary, plot_emrl, read_csv

        eval_csv = self.logger.path("emrl_eval")
        fig = plot_emrl(self.logger.path("emrl_episodes"), self.run_dir / "fig7_emrl.png", eval_csv,
                        self.settings.plot_group, return_per=self.settings.return_per)
        mem = self.loss.memory
        best = float(mem["episode_return"].max()) if mem.batch_size[0] else float("nan")
        evaluations = mean_policy_summary(read_csv(eval_csv) if eval_csv.is_file() else {})
        log.info("EM-RL done: %d updates%s, best episode return %.4g, %s; learned CFV in %s (load_cfv_checkpoint), %s",
                 self.updates_done, " (converged)" if self.converged() else "", best, evaluations,
                 self.checkpoint_path, fig)
        return {"theta": self.net.theta.detach().clone(), "best_return": best, "figure": fig,
                "checkpoint": self.checkpoint_path, "csv": self.logger.path("emrl_episodes")}


def run_emrl(cfg: Any) -> dict[str, Any]:
    """Build an :class:`EMRLTrainer` from ``cfg`` and train it."""
    return EMRLTrainer(cfg).train()
