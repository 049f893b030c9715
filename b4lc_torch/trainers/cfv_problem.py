"""The CFV problem that EM-RL (:mod:`.emrl`) and PPO (:mod:`.ppo`) both learn (Section V-B).

* :class:`ReflexProblem`: episodes of the controller with a learned CFV slot on task ``rough``
  (flat start, then structures up to ``max_height``), a fresh terrain per episode drawn from the
  run seed, ending on a fall or at ``steps`` walking steps, with ``time_limit`` as a safety net.
  Return ``R = sum_t exp(-k |dXcom_t|)`` over the 25 ms samples (Eqs. (11), (14)):
  :func:`b4lc_torch.metrics.emrl_return.xcom_return` (``return_per="step"``: per walking step).
* :func:`cfv_network`: the CFV network a trainer's settings describe.
* :func:`mean_policy_row`: the evaluation of the current mean policy, always on the same
  terrains (own seed stream), so that the learning curve follows theta, not the terrains' luck.
"""
from __future__ import annotations

import functools
import logging

import torch
from tensordict import TensorDict

from b4lc_torch.control.controller import B4LC
from b4lc_torch.control.reflexes.cfv import CFVSlot
from b4lc_torch.modules.cfv import CFVNetwork, RBFBasis
from b4lc_torch.rollout import rollout_batch
from b4lc_torch.trainers.base import episode_seed
from b4lc_torch.trainers.settings import CFVTaskSettings
from b4lc_torch.workers import default_threads, make_workers
from suites import terrain

log = logging.getLogger("b4lc_torch.train")

__all__ = ["EVAL_COLUMNS", "RETURN_FUNCTIONS", "ReflexProblem", "cfv_network", "mean_policy_row"]

#: ``trainer.return_per`` -> the function of :mod:`b4lc_torch.metrics` that returns an episode's return.
RETURN_FUNCTIONS = {"time": "xcom_return", "step": "xcom_return_per_step"}
EVAL_COLUMNS = ("update", "episodes", "return", "return_min", "return_max", "walking_steps", "fell",
                "theta_norm")
#: Seed streams of :func:`~b4lc_torch.trainers.base.episode_seed`: training episodes and
#: mean-policy evaluations.
TRAIN_STREAM, EVAL_STREAM = 1, 2


def cfv_network(s: CFVTaskSettings, seed: int) -> CFVNetwork:
    """The CFV network of the settings ``s``, ``theta`` drawn with ``seed``."""
    r = s.rbf
    return CFVNetwork(RBFBasis(tuple(r.centers_per_dim), tuple(r.low), tuple(r.high), r.width_factor),
                      output_scale=s.output_scales, max_torque=s.output_limits, init_std=s.init_std,
                      seed=seed, n_outputs=s.n_outputs)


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

        returns = getattr(F, RETURN_FUNCTIONS[return_per])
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

    @classmethod
    def of(cls, s: CFVTaskSettings, controller_config: dict, slot: CFVSlot, compile: bool,
           **kwargs) -> ReflexProblem:
        """The problem of a CFV trainer's settings ``s``."""
        return cls(controller_config, slot, steps=s.steps, time_limit=s.time_limit, max_height=s.max_height,
                   density=s.density, reward_gain=s.reward_gain, num_threads=s.num_threads,
                   compile=compile, **kwargs)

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
                                    num_threads=self.num_threads, keys=self._keys)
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


def mean_policy_row(problem: ReflexProblem, seed: int, n: int, theta: torch.Tensor) -> dict[str, float]:
    """A row of the mean-policy evaluation log (``EVAL_COLUMNS`` but ``update`` and ``episodes``):
    Eq. (11)'s return of the current theta on ``n`` robots, always the same terrains of the run
    ``seed`` (own seed stream), so that the learning curve follows theta, not the terrains' luck."""
    res = problem.run(None, episode_seed(seed, 0, n, EVAL_STREAM), n=n)
    r = res["return"]
    return {"return": float(r.mean()), "return_min": float(r.min()), "return_max": float(r.max()),
            "walking_steps": float(res["walking_steps"].float().mean()), "fell": int(res["fell"].sum()),
            "theta_norm": float(theta.detach().norm())}
