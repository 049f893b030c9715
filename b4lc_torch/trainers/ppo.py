"""PPO of the learned CFV reflexes with stock TorchRL parts, beside EM-RL (:mod:`.emrl`).

* **env** -- :func:`~b4lc_torch.envs.make_reflex_env`: one step is one CFV decision of cyclic
  walking (25 ms, Sec. IV-C), observation the per-leg CFV state ``s``, action the two ankle
  torques, reward Eq. (14) ``exp(-k |dXcom|)`` over the step; an episode ends at a fall or after
  ``steps`` walking steps, on rough ground up to ``max_height``, as EM-RL's episodes. Wrapped in
  ``RewardSum`` (episode returns) and ``StepCounter`` (decisions per episode).
* **policy** -- :func:`~b4lc_torch.modules.make_cfv_actor`: ``a ~ N(theta^T Phi(s), sigma^2)``,
  the RBF features of Eq. (10), ``sigma`` learned within ``[sigma_min, sigma_max]``; its mean
  is the network that ``load_cfv_checkpoint`` rebuilds and ``scripts/evaluate.py checkpoint=``
  runs. The critic is an MLP over the two legs' states.
* **learner** -- torchrl's ``Collector`` (``frames_per_batch`` decisions of ``num_envs`` robots),
  ``GAE`` and ``ClipPPOLoss``, ``epochs`` passes of shuffled minibatches per batch, Adam.
* **logger** -- one CSV row per finished episode (``ppo_episodes.csv``: return over the
  decisions, walking steps, fall), one per batch (``ppo_batches.csv``: losses, sigma), one per
  evaluation of the mean policy (``ppo_eval.csv``: the EM-RL return of Eq. (11) on
  ``eval_episodes`` fresh robots, :class:`~b4lc_torch.trainers.emrl.ReflexProblem`, every
  ``eval_every`` batches), mirrored to a TorchRL logger; tqdm bar over the frames.

Every batch ends with an atomic checkpoint (``checkpoint.pt``, kind ``"ppo"``): actor, critic and
optimiser state, the counters, the logs and the CFV layout. ``resume=true`` continues from it
with fresh episodes (the episodes under way at the checkpoint are not resumed). At the end the
learning curve is drawn (``fig7_ppo.png``, the layout of Fig. 7).
"""
from __future__ import annotations

import logging
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch
from torch import nn
from torchrl.collectors import Collector
from torchrl.envs import RewardSum, StepCounter, TransformedEnv
from torchrl.modules import MLP, ValueOperator
from torchrl.objectives import ClipPPOLoss
from torchrl.objectives.value import GAE

from b4lc_torch.checkpoints import save_checkpoint
from b4lc_torch.control.reflexes.cfv import CFVSlot, cfv_layout
from b4lc_torch.control.presets import load_config
from b4lc_torch.envs.reflex import make_reflex_env
from b4lc_torch.modules.actor import BoundedScale, make_cfv_actor
from b4lc_torch.modules.cfv import CFVNetwork, RBFBasis
from b4lc_torch.trainers.base import (
    CHECKPOINT_NAME,
    ConfigError,
    RunLogger,
    check_float,
    check_int,
    check_keys,
    episode_seed,
    make_progress,
    open_run,
)
from b4lc_torch.trainers.emrl import (
    EVAL_COLUMNS,
    TRAIN_STREAM,
    ReflexProblem,
    cfv_task_settings,
    mean_policy_row,
)

log = logging.getLogger("b4lc_torch.train")

__all__ = ["PPO_KEYS", "PPOSettings", "PPOTrainer", "run_ppo"]

PPO_KEYS = ("name", "frames", "frames_per_batch", "num_envs", "epochs", "minibatch", "actor_lr",
            "critic_lr", "gamma", "lmbda", "clip_epsilon", "entropy_coeff", "critic_coeff", "max_grad_norm",
            "sigma_init", "sigma_min", "sigma_max", "critic_cells", "reward_gain", "rbf", "output_scale",
            "max_torque", "init_std", "max_height", "density", "steps", "time_limit", "base_controller",
            "eval_every", "eval_episodes", "plot_group", "num_threads")
PPO_MUTABLE = ("frames", "eval_every", "eval_episodes", "plot_group", "num_threads")
EPISODE_COLUMNS = ("update", "episode", "frames", "return", "walking_steps", "fell", "decisions", "sigma")
BATCH_COLUMNS = ("update", "frames", "episodes", "reward_mean", "loss_objective", "loss_critic",
                 "loss_entropy", "sigma", "theta_norm", "seconds")


@dataclass(frozen=True)
class PPOSettings:
    """Validated PPO trainer settings (``configs/trainer/ppo.yaml``)."""

    frames: int
    frames_per_batch: int
    num_envs: int
    epochs: int
    minibatch: int
    actor_lr: float
    critic_lr: float
    gamma: float
    lmbda: float
    clip_epsilon: float
    entropy_coeff: float
    critic_coeff: float
    max_grad_norm: float
    sigma_init: float
    sigma_min: float
    sigma_max: float
    critic_cells: tuple[int, ...]
    reward_gain: float
    centers_per_dim: tuple[int, ...]
    low: tuple[float, ...]
    high: tuple[float, ...]
    width_factor: float
    output_scale: float
    max_torque: float
    init_std: float
    max_height: float
    density: float
    steps: int
    time_limit: float
    base_controller: str | Path
    eval_every: int
    eval_episodes: int
    plot_group: int | None
    num_threads: int | None

    @property
    def batches(self) -> int:
        return -(-self.frames // self.frames_per_batch)

    @classmethod
    def from_config(cls, t: Mapping[str, Any]) -> PPOSettings:
        check_keys(t, PPO_KEYS)
        optional = ("plot_group", "num_threads", "density")
        missing = [k for k in PPO_KEYS if k not in t and k not in optional]
        if missing:
            raise ConfigError(f"trainer.{missing[0]}: missing setting")
        num_envs = check_int(t, "num_envs", ge=1)
        per_batch = check_int(t, "frames_per_batch", ge=num_envs)
        if per_batch % num_envs:
            raise ConfigError(f"trainer.frames_per_batch: must be a multiple of trainer.num_envs={num_envs}, "
                              f"got {per_batch}")
        cells = t.get("critic_cells")
        if (not isinstance(cells, Sequence) or isinstance(cells, str)
                or any(isinstance(c, bool) or not isinstance(c, int) or c < 1 for c in cells)):
            raise ConfigError(f"trainer.critic_cells: must be a list of layer widths >= 1, got {cells!r}")
        sigma = {k: check_float(t, k, gt=0.0) for k in ("sigma_init", "sigma_min", "sigma_max")}
        if not sigma["sigma_min"] <= sigma["sigma_init"] <= sigma["sigma_max"]:
            raise ConfigError(f"trainer.sigma_init: must lie in [sigma_min, sigma_max], got {sigma}")
        return cls(
            frames=check_int(t, "frames", ge=1), frames_per_batch=per_batch, num_envs=num_envs,
            epochs=check_int(t, "epochs", ge=1), minibatch=check_int(t, "minibatch", ge=1),
            actor_lr=check_float(t, "actor_lr", gt=0.0), critic_lr=check_float(t, "critic_lr", gt=0.0),
            gamma=check_float(t, "gamma", gt=0.0, le=1.0), lmbda=check_float(t, "lmbda", ge=0.0, le=1.0),
            clip_epsilon=check_float(t, "clip_epsilon", gt=0.0), entropy_coeff=check_float(t, "entropy_coeff", ge=0.0),
            critic_coeff=check_float(t, "critic_coeff", ge=0.0), max_grad_norm=check_float(t, "max_grad_norm", gt=0.0),
            **sigma, critic_cells=tuple(int(c) for c in cells), **cfv_task_settings(t, max_torque_optional=False))


class PPOTrainer:
    """PPO of the CFV reflexes: reflex env + Gaussian CFV actor + ClipPPOLoss + RunLogger (see
    module docs). ``cfg``: the full training config (``configs/train.yaml`` with ``trainer=ppo``);
    all settings are checked here, before any simulation runs."""

    kind = "ppo"

    def __init__(self, cfg: Any):
        self.run, trainer, self.seed, self.run_dir, ck = open_run(cfg, PPO_KEYS, "ppo", PPO_MUTABLE)
        self.settings = s = PPOSettings.from_config(trainer)
        self.trainer_cfg = trainer
        self.base_config = ck["controller_config"] if ck is not None else load_config(s.base_controller)
        self.base_controller = str(ck["base_controller"] if ck is not None else s.base_controller)
        self.net = CFVNetwork(RBFBasis(s.centers_per_dim, s.low, s.high, s.width_factor),
                              output_scale=s.output_scale, max_torque=s.max_torque, init_std=s.init_std,
                              seed=self.seed)
        self.actor = make_cfv_actor(self.net, sigma_init=s.sigma_init, sigma_min=s.sigma_min,
                                    sigma_max=s.sigma_max)
        torch.manual_seed(self.seed)
        self.critic = ValueOperator(nn.Sequential(nn.Flatten(-2), MLP(in_features=6, out_features=1,
                                                                      num_cells=list(s.critic_cells))),
                                    in_keys=["cfv_state"])
        self.loss = ClipPPOLoss(self.actor, self.critic, clip_epsilon=s.clip_epsilon,
                                entropy_coeff=s.entropy_coeff, critic_coeff=s.critic_coeff,
                                normalize_advantage=True)
        self.gae = GAE(gamma=s.gamma, lmbda=s.lmbda, value_network=self.critic)
        self.optim = torch.optim.Adam([{"params": self.actor.parameters(), "lr": s.actor_lr},
                                       {"params": self.critic.parameters(), "lr": s.critic_lr}])
        self.batches_done = self.frames_done = self.episodes_done = 0
        history = None
        if ck is not None:
            self.actor.load_state_dict(ck["actor"])
            self.critic.load_state_dict(ck["critic"])
            optim = dict(ck["optim"])
            optim["state"] = {int(k): v for k, v in optim["state"].items()}  # keys made str on saving
            self.optim.load_state_dict(optim)
            self.batches_done, self.frames_done, self.episodes_done = ck["iteration"], ck["frames"], ck["episodes"]
            history = ck["history"]
            log.info("resuming PPO from %s after %d batches", ck["resumed_from"], self.batches_done)
        self.logger = RunLogger(self.run_dir, {"ppo_episodes": EPISODE_COLUMNS, "ppo_batches": BATCH_COLUMNS,
                                               "ppo_eval": EVAL_COLUMNS},
                                logger_type=self.run["logger"], exp_name="ppo", history=history)
        self.problem = ReflexProblem(self.base_config, CFVSlot(self.net), steps=s.steps, time_limit=s.time_limit,
                                     max_height=s.max_height, density=s.density, reward_gain=s.reward_gain,
                                     num_threads=s.num_threads, compile=self.run["compile"])

    @property
    def checkpoint_path(self) -> Path:
        return self.run_dir / CHECKPOINT_NAME

    @property
    def sigma(self) -> float:
        return float(next(m for m in self.actor.modules() if isinstance(m, BoundedScale)).sigma.detach())

    def make_env(self) -> TransformedEnv:
        """The reflex env of the next batches (seeded from the run seed and the batches done)."""
        s = self.settings
        env = make_reflex_env("rough", s.num_envs, episode_seed(self.seed, self.batches_done, s.num_envs, TRAIN_STREAM),
                              controller=self.base_config, max_torque=s.max_torque, reward_gain=s.reward_gain,
                              steps=s.steps, time_limit=s.time_limit, compile_controller=self.run["compile"],
                              max_height=s.max_height, density=s.density, num_threads=s.num_threads)
        return TransformedEnv(env, RewardSum()).append_transform(StepCounter())

    def learn(self, data) -> dict[str, float]:
        """GAE over the batch ``[num_envs, T]``, then ``epochs`` passes of ClipPPOLoss over
        shuffled minibatches; returns the mean losses."""
        s = self.settings
        self.gae(data)
        flat = data.reshape(-1)
        sums: dict[str, float] = {}
        n = 0
        for _ in range(s.epochs):
            for idx in torch.randperm(flat.shape[0]).split(s.minibatch):
                out = self.loss(flat[idx])
                total = out["loss_objective"] + out["loss_critic"] + out["loss_entropy"]
                total.backward()
                nn.utils.clip_grad_norm_(self.loss.parameters(), s.max_grad_norm)
                self.optim.step()
                self.optim.zero_grad()
                for k in ("loss_objective", "loss_critic", "loss_entropy"):
                    sums[k] = sums.get(k, 0.0) + float(out[k].detach())
                n += 1
        return {k: v / n for k, v in sums.items()}

    def log_batch(self, data, losses: dict[str, float], seconds: float) -> dict[str, Any]:
        """Log the episodes that ended in ``data`` and the batch; returns a summary."""
        s, b = self.settings, self.batches_done
        nxt = data.get("next")
        done = nxt.get("done").squeeze(-1)
        sigma = self.sigma
        self.frames_done += data.numel()
        returns = nxt.get("episode_reward")[done].reshape(-1)
        for ret, steps, fell, decisions in zip(returns.tolist(), nxt.get("walking_steps")[done].reshape(-1).tolist(),
                                               nxt.get("terminated")[done].reshape(-1).tolist(),
                                               nxt.get("step_count")[done].reshape(-1).tolist()):
            self.logger.log("ppo_episodes", {"update": b, "episode": self.episodes_done, "frames": self.frames_done,
                                             "return": ret, "walking_steps": steps, "fell": float(fell),
                                             "decisions": decisions, "sigma": sigma}, step=self.episodes_done)
            self.episodes_done += 1
        self.logger.log("ppo_batches", {"update": b, "frames": self.frames_done, "episodes": self.episodes_done,
                                        "reward_mean": float(nxt.get("reward").mean()), **losses, "sigma": sigma,
                                        "theta_norm": float(self.net.theta.detach().norm()), "seconds": seconds},
                        step=b)
        out = {"update": b, "return_mean": float(returns.mean()) if returns.numel() else float("nan"),
               "sigma": sigma}
        if s.eval_every and (b + 1) % s.eval_every == 0:
            out["eval_return"] = self.evaluate(b)
        return out

    def evaluate(self, b: int) -> float:
        """EM-RL return (Eq. (11)) of the mean policy after batch ``b`` (-1: the initial one),
        :func:`~b4lc_torch.trainers.emrl.mean_policy_row`."""
        row = mean_policy_row(self.problem, self.seed, self.settings.eval_episodes, self.net.theta)
        self.logger.log("ppo_eval", {"update": b, "episodes": self.episodes_done, **row}, step=b + 1)
        return row["return"]

    def state_dict(self) -> dict[str, Any]:
        return {"config": {**self.run, "trainer": self.trainer_cfg}, "iteration": self.batches_done,
                "frames": self.frames_done, "episodes": self.episodes_done,
                "actor": self.actor.state_dict(), "critic": self.critic.state_dict(),
                "optim": self.optim.state_dict(), "cfv": cfv_layout(self.net), "sigma": self.sigma,
                "history": self.logger.state_dict(), "controller_config": self.base_config,
                "base_controller": self.base_controller}

    def save_checkpoint(self) -> Path:
        return save_checkpoint(self.checkpoint_path, self.kind, self.state_dict())

    def train(self) -> dict[str, Any]:
        """Collect and learn until ``frames`` decisions, checkpointing every batch; then the figure."""
        s = self.settings
        bar = make_progress(s.batches * s.frames_per_batch, self.frames_done, "ppo", self.run["progress"])
        left = (s.batches - self.batches_done) * s.frames_per_batch
        collector = None
        try:
            if self.batches_done == 0 and s.eval_every:
                self.evaluate(-1)  # the initial CFV, the start of the mean-policy curve
            if left > 0:
                torch.manual_seed(episode_seed(self.seed, self.batches_done, 1, TRAIN_STREAM))
                collector = Collector(self.make_env(), self.actor, frames_per_batch=s.frames_per_batch,
                                      total_frames=left, auto_register_policy_transforms=False)
                t0 = time.perf_counter()
                for data in collector:
                    out = self.log_batch(data, self.learn(data), time.perf_counter() - t0)
                    self.batches_done += 1
                    self.save_checkpoint()
                    bar.update(data.numel())
                    bar.set_postfix(R=f"{out['return_mean']:.4g}", sigma=f"{out['sigma']:.3g}")
                    t0 = time.perf_counter()
        finally:
            if collector is not None:
                collector.shutdown()
            bar.close()
            self.logger.close()
            self.problem.close()
        return self.finish()

    def finish(self) -> dict[str, Any]:
        from b4lc_torch.plots import plot_emrl

        fig = plot_emrl(self.logger.path("ppo_episodes"), self.run_dir / "fig7_ppo.png", self.logger.path("ppo_eval"),
                        self.settings.plot_group, title="PPO of the CFV reflexes (torchrl ClipPPOLoss)")
        rows = self.logger.history["ppo_eval"]
        best = max((r["return"] for r in rows), default=float("nan"))
        log.info("PPO done: %d batches, %d frames, %d episodes; learned CFV (the mean policy) in %s "
                 "(load_cfv_checkpoint), %s", self.batches_done, self.frames_done, self.episodes_done,
                 self.checkpoint_path, fig)
        return {"theta": self.net.theta.detach().clone(), "best_return": best, "figure": fig,
                "checkpoint": self.checkpoint_path, "csv": self.logger.path("ppo_episodes")}


def run_ppo(cfg: Any) -> dict[str, Any]:
    """Build a :class:`PPOTrainer` from ``cfg`` and train it."""
    return PPOTrainer(cfg).train()
