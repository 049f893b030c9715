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
  ``eval_episodes`` fresh robots, :class:`~b4lc_torch.trainers.cfv_problem.ReflexProblem`, every
  ``eval_every`` batches), mirrored to a TorchRL logger; tqdm bar over the frames.

Settings: :class:`~b4lc_torch.trainers.settings.PPOSettings`.
Every batch ends with an atomic checkpoint (``checkpoint.pt``, kind ``"ppo"``): actor, critic and
optimiser state, the counters, the logs, the CFV layout and the episodes under way
(:meth:`PPOTrainer.runtime_state`). ``resume=true`` continues from it: the resumed run collects
and logs what the uninterrupted run does. At the end the learning curve is drawn (``fig7_ppo.png``, the layout of Fig. 7).
"""
from __future__ import annotations

import logging
import time
from typing import Any

import torch
from tensordict import TensorDict
from torch import nn
from torchrl.collectors import Collector
from torchrl.envs import RewardSum, StepCounter, TransformedEnv
from torchrl.modules import MLP, ValueOperator
from torchrl.objectives import ClipPPOLoss
from torchrl.objectives.value import GAE

from b4lc_torch.control.presets import preset_reference
from b4lc_torch.control.reflexes.cfv import CFVSlot, cfv_layout
from b4lc_torch.envs.reflex import make_reflex_env
from b4lc_torch.modules.actor import BoundedScale, make_cfv_actor
from b4lc_torch.trainers.base import Trainer, episode_seed
from b4lc_torch.trainers import cfv_problem as cfv
from b4lc_torch.trainers.settings import PPOSettings

log = logging.getLogger("b4lc_torch.train")

__all__ = ["PPOSettings", "PPOTrainer", "run_ppo"]

EPISODE_COLUMNS = ("update", "episode", "frames", "return", "walking_steps", "fell", "decisions", "sigma")
BATCH_COLUMNS = ("update", "frames", "episodes", "reward_mean", "loss_objective", "loss_critic",
                 "loss_entropy", "sigma", "theta_norm", "seconds")


class PPOTrainer(Trainer):
    """PPO of the CFV reflexes: reflex env + Gaussian CFV actor + ClipPPOLoss + RunLogger (see
    module docs)."""

    kind = "ppo"
    settings_class = PPOSettings
    tables = {"ppo_episodes": EPISODE_COLUMNS, "ppo_batches": BATCH_COLUMNS, "ppo_eval": cfv.EVAL_COLUMNS}

    def build(self, ck: dict | None) -> None:
        s = self.settings
        self.base_config = self.load_controller(preset_reference(s.base_controller), ck)
        self.net = cfv.cfv_network(s, self.seed)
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
        self.collector = None
        self._runtime = None if ck is None else ck.get("runtime")
        if ck is not None:
            self.actor.load_state_dict(ck["actor"])
            self.critic.load_state_dict(ck["critic"])
            optim = dict(ck["optim"])
            optim["state"] = {int(k): v for k, v in optim["state"].items()}  # keys made str on saving
            self.optim.load_state_dict(optim)
            self.batches_done, self.frames_done, self.episodes_done = ck["iteration"], ck["frames"], ck["episodes"]
        self.problem = cfv.ReflexProblem.of(s, self.base_config, CFVSlot(self.net), self.run.compile)

    @property
    def iteration(self) -> int:
        return self.batches_done

    progress_total = property(lambda self: self.settings.batches * self.settings.frames_per_batch)
    step_name = "batch"
    total_steps = property(lambda self: self.settings.batches)
    progress_done = property(lambda self: self.frames_done)

    def done(self) -> bool:
        return self.batches_done >= self.settings.batches

    @property
    def sigma(self) -> float:
        return float(next(m for m in self.actor.modules() if isinstance(m, BoundedScale)).sigma.detach())

    def make_env(self) -> TransformedEnv:
        """The reflex env of the next batches (seeded from the run seed and the batches done)."""
        s = self.settings
        env = make_reflex_env("rough", s.num_envs, episode_seed(self.seed, self.batches_done, s.num_envs, cfv.TRAIN_STREAM),
                              controller=self.base_config, max_torque=s.max_torque, reward_gain=s.reward_gain,
                              steps=s.steps, time_limit=s.time_limit, compile_controller=self.run.compile,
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
        :func:`~b4lc_torch.trainers.cfv_problem.mean_policy_row`."""
        row = cfv.mean_policy_row(self.problem, self.seed, self.settings.eval_episodes, self.net.theta)
        self.logger.log("ppo_eval", {"update": b, "episodes": self.episodes_done, **row}, step=b + 1)
        return row["return"]

    def trainer_state(self) -> dict[str, Any]:
        state = {"frames": self.frames_done, "episodes": self.episodes_done,
                 "actor": self.actor.state_dict(), "critic": self.critic.state_dict(),
                 "optim": self.optim.state_dict(), "cfv": cfv_layout(self.net), "sigma": self.sigma}
        if self.collector is not None:
            state["runtime"] = self.runtime_state()
        return state

    def runtime_state(self) -> dict[str, Any]:
        """What the next batch continues from: the episodes under way (the reflex env's
        :meth:`~b4lc_torch.envs.reflex.ReflexEnv.runtime_state` and the collector's carried
        observations, episode returns and counters) and torch's RNG (the exploration noise)."""
        return {"env": self.collector.env.base_env.runtime_state(),
                "carrier": self.collector._carrier.to_dict(),
                "rng": torch.get_rng_state()}

    def load_runtime_state(self, state: dict[str, Any]) -> None:
        """Continue the episodes of :meth:`runtime_state` in the new collector: a run resumed
        after batch k collects batch k + 1 as the uninterrupted run does."""
        self.collector.env.base_env.load_runtime_state(state["env"])
        carrier = self.collector._carrier  # torchrl keeps no public handle on it
        carrier.update(TensorDict.from_dict(state["carrier"], batch_size=carrier.batch_size))
        torch.set_rng_state(state["rng"])

    def start(self) -> None:
        """The initial CFV's evaluation (the start of the mean-policy curve), then the collector
        of the remaining frames."""
        s = self.settings
        if self.batches_done == 0 and s.eval_every:
            self.evaluate(-1)
        left = (s.batches - self.batches_done) * s.frames_per_batch
        if left > 0:
            torch.manual_seed(episode_seed(self.seed, self.batches_done, 1, cfv.TRAIN_STREAM))
            self.collector = Collector(self.make_env(), self.actor, frames_per_batch=s.frames_per_batch,
                                       total_frames=left, auto_register_policy_transforms=False)
            if self._runtime is not None:
                self.load_runtime_state(self._runtime)
            self._batches = iter(self.collector)

    def step(self) -> dict[str, Any]:
        """Collect one batch, learn from it, log it."""
        t0 = time.perf_counter()
        data = next(self._batches)
        out = self.log_batch(data, self.learn(data), time.perf_counter() - t0)
        self.batches_done += 1
        return out

    def postfix(self, out: dict[str, Any]) -> dict[str, str]:
        return {"R": f"{out['return_mean']:.4g}", "sigma": f"{out['sigma']:.3g}"}

    def stop(self) -> None:
        if self.collector is not None:
            self.collector.shutdown()
            self.collector = None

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
