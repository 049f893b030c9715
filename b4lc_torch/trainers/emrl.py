"""EM-RL trainer for the learned CFV reflexes (paper Sections IV, V-B, Fig. 7).

* **policy** -- a :class:`~b4lc_torch.modules.CFVNetwork` (Eq. (10), RBF features of the
  per-leg state) plugged into the controller's ``cfv`` slot through
  :class:`~b4lc_torch.checkpoints.CFVSlot`; the slot holds per-robot parameters ``[K, F]`` so the
  K exploratory episodes ``theta_k`` of one update run side by side in one batched env (the
  network's batched-theta forward). ``K = 1`` is the paper's protocol. ``terrains`` M > 1 runs
  each ``theta_k`` on M terrains and learns from its mean return (less noise in the best-sigma
  ranking; M = 1: the paper).
* **problem** -- :class:`~b4lc_torch.trainers.cfv_problem.ReflexProblem`: episodes on task
  ``rough`` (flat start, then structures up to ``max_height`` = 4 cm), the env of update ``u``
  seeded from ``(seed, u)``; return Eqs. (11), (14).
* **learner** -- :class:`~b4lc_torch.objectives.EMRLLoss`: ``explore(K)``, ``add_episodes``,
  ``update()`` (Eq. (12) with the best-sigma importance sampler of Eq. (13)).
* **logger** -- one CSV row per episode (``emrl_episodes.csv``: return, steps, exploration
  scale, ...), one per evaluation of the current mean policy (``emrl_eval.csv``, before the
  first update and every ``eval_every`` updates, the same terrains each time, own seed stream, no
  effect on training), mirrored to a TorchRL logger;
  tqdm bar.

Settings: :class:`~b4lc_torch.trainers.settings.EMRLSettings` (defaults: the paper's protocol).
Every update ends with an atomic checkpoint (``checkpoint.pt``): the loss state (theta, episode
memory, exploration RNG and scale) plus the CFV layout -- ``load_cfv_checkpoint(path)`` rebuilds
the learned reflex from it. ``resume=true`` reproduces an uninterrupted run exactly. At the end
Fig. 7 is drawn (``fig7_emrl.png``).
"""
from __future__ import annotations

import logging
import time
from typing import Any

import torch
from tensordict import TensorDict

from b4lc_torch.control.presets import preset_reference
from b4lc_torch.control.reflexes.cfv import CFVSlot, cfv_layout
from b4lc_torch.objectives.emrl import EMRLLoss
from b4lc_torch.trainers.base import Trainer, episode_seed
from b4lc_torch.trainers.cfv_problem import (
    EVAL_COLUMNS,
    TRAIN_STREAM,
    ReflexProblem,
    cfv_network,
    mean_policy_row,
)
from b4lc_torch.trainers.settings import EMRLSettings

log = logging.getLogger("b4lc_torch.train")

__all__ = ["EMRLSettings", "EMRLTrainer", "run_emrl"]

EPISODE_COLUMNS = ("update", "episode", "k", "return", "raw_return", "walking_steps", "fell",
                   "episode_steps", "episode_seconds", "explore_scale", "theta_norm", "update_delta_inf",
                   "return_selected_mean", "memory_best_return", "seconds")


class EMRLTrainer(Trainer):
    """EM-RL of the CFV reflexes: ReflexProblem + EMRLLoss + RunLogger (see module docs)."""

    kind = "emrl"
    settings_class = EMRLSettings
    tables = {"emrl_episodes": EPISODE_COLUMNS, "emrl_eval": EVAL_COLUMNS}

    def build(self, ck: dict | None) -> None:
        s = self.settings
        self.base_config = self.load_controller(preset_reference(s.base_controller), ck)
        self.net = cfv_network(s, self.seed)
        self.slot = CFVSlot(self.net)
        self.loss = EMRLLoss(self.net, num_best=s.num_best, explore_scale=s.explore_scale,
                             explore_decay=s.decay, min_scale=s.min_scale,
                             memory_updates=s.memory_updates, seed=self.seed)
        self.problem = ReflexProblem.of(s, self.base_config, self.slot, self.run.compile, workers=s.workers,
                                        backend=s.backend, ray_address=self.run.ray.address,
                                        return_per=s.return_per)
        if ck is not None:
            self.loss.load_state_dict(ck["loss"])

    @property
    def iteration(self) -> int:
        return self.loss.update_count

    updates_done = iteration
    progress_total = property(lambda self: self.settings.updates)
    step_name = "update"

    def done(self) -> bool:
        return self.updates_done >= self.settings.updates or self.converged()

    def step(self) -> dict[str, Any]:
        """One update: explore K theta_k, run the K episodes, store them, update theta (Eq. 12),
        log, maybe evaluate the mean policy. Returns a summary."""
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
            row = {c: float(res[c][k]) for c in ("return", "raw_return", "walking_steps", "fell",
                                                   "episode_steps", "episode_seconds")}
            self.logger.log("emrl_episodes", {
                "update": u, "episode": u * s.K + k, "k": k, **row, "explore_scale": scale,
                "theta_norm": float(theta_k[k].norm()), "update_delta_inf": float(diag["delta_inf"]),
                "return_selected_mean": float(diag["return_selected_mean"]),
                "memory_best_return": best_mem, "seconds": seconds}, step=u * s.K + k)
        out = {"update": u, "return_mean": float(res["return"].mean()), "best_return": best_mem,
               "explore_scale": scale}
        if s.eval_every and (u + 1) % s.eval_every == 0:
            out["eval_return"] = self.evaluate(u)
        return out

    def postfix(self, out: dict[str, Any]) -> dict[str, str]:
        return {"R": f"{out['return_mean']:.4g}", "best": f"{out['best_return']:.4g}",
                "scale": f"{out['explore_scale']:.3g}"}

    def run_explorations(self, theta_k: torch.Tensor, u: int) -> TensorDict:
        """The episodes of update ``u``: each ``theta_k`` on ``terrains`` M terrains (robot
        ``k*M + j`` runs ``theta_k`` on terrain j), every entry the mean over its M episodes
        (``fell``: the fraction that fell; ``raw_return``: Eq. (11) before any common-terrain
        normalisation, which ``return``, the EM-RL input, may hold). M = 1 is the paper's one
        episode per exploration."""
        s = self.settings
        m, k = s.terrains, theta_k.shape[0]
        seed = episode_seed(self.seed, u, k * m, TRAIN_STREAM)
        if s.common_terrain:
            # The K explorations on the same M terrains, each return relative to the mean return
            # of the K on that terrain, so that the best-sigma memory ranks policies, not how kind
            # each episode's terrain was.
            res = self.problem.run(theta_k.repeat_interleave(m, 0), seed,
                                   terrain_seed=(seed + torch.arange(m)).repeat(k)).reshape(k, m)
            ret = res["return"]
            res.set("raw_return", ret.clone())
            res.set("return", ret / ret.mean(0))
        else:
            res = self.problem.run(theta_k.repeat_interleave(m, 0), seed).reshape(k, m)
            res.set("raw_return", res["return"].clone())
        return res.apply(lambda x: x.to(torch.float64).mean(1), batch_size=[k])

    def evaluate(self, u: int) -> float:
        """Mean-policy return after update ``u`` (-1: theta_0), :func:`mean_policy_row`."""
        s = self.settings
        row = mean_policy_row(self.problem, self.seed, s.eval_episodes, self.net.theta)
        self.logger.log("emrl_eval", {"update": u, "episodes": (u + 1) * s.K, **row}, step=u + 1)
        return row["return"]

    def trainer_state(self) -> dict[str, Any]:
        return {"loss": dict(self.loss.state_dict()), "cfv": cfv_layout(self.net)}

    def converged(self) -> bool:
        """Algorithm 1's stop, ``theta_{e+1} = theta_e``: the last ``converge_patience`` updates
        each moved theta by less than ``converge_tol`` (max-norm); never without a tolerance."""
        s = self.settings
        return s.converge_tol is not None and self.loss.converged(s.converge_tol, s.converge_patience)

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
