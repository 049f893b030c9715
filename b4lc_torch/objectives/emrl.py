"""Expectation-Maximisation based RL (EM-RL, PoWER-style) for the CFV reflexes.

Implements Section IV-B / IV-C of the paper (after Kober & Peters):

* policy ``a(t) = theta^T Phi(s)`` (Eq. (10), :class:`b4lc_torch.modules.CFVNetwork`);
* episode return ``R(e) = sum_{t=1}^{t_e} r(t)`` (Eq. (11)) of the instant reward
  ``r(t) = exp(-k |dXcom_t|)`` every 25 ms (Eq. (14)): :mod:`b4lc_torch.metrics.emrl_return`;
* parameter update (Eq. (12)) with the importance sampler of Eq. (13), which
  keeps the ``sigma`` best episodes among *all* past episodes::

      theta_{e+1} = theta_e + sum_k (theta_k - theta_e) R_k / sum_k R_k,
      k over the sigma episodes with the highest returns ever seen.

Exploration is in parameter space, once per episode:
``theta_k = theta_e + eps``, ``eps ~ N(0, explore_scale^2 I)``.

Typical loop (explicit path)::

    loss = EMRLLoss(cfv_net, num_best=10, explore_scale=0.5, seed=0)
    while not loss.converged(1e-4):
        theta_k = loss.explore(K)                    # [K, n_params]
        R = run_episodes(theta_k)                    # [K], Eq. (11)/(14)
        loss.add_episodes(theta_k, R)
        diagnostics = loss.update()                  # Eq. (12)/(13), in place

Optimiser path (TorchRL style)::

    opt = torch.optim.SGD(loss.parameters(), lr=1.0)
    loss.add_episodes(theta_k, R)
    out = loss(loss.memory)          # or loss(): the whole episode memory
    out["loss_emrl"].backward(); opt.step(); opt.zero_grad()
    loss.post_step()                 # exploration decay / counters / converged()
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.utils import NestedKey
from torch import nn
from torchrl.objectives import LossModule

__all__ = ["EMRLLoss"]


def _check_returns(returns: torch.Tensor) -> None:
    if returns.numel() and not bool(torch.isfinite(returns).all()):
        raise ValueError("EM-RL episode returns must be finite; got non-finite values.")
    if returns.numel() and bool((returns <= 0).any()):
        raise ValueError(
            "EM-RL episode returns must be strictly positive (Eq. (12) weights episodes by R, "
            "and the reward of Eq. (14) exp(-k|dXcom|) is always > 0); got min return "
            f"{returns.min().item()!r}."
        )


class EMRLLoss(LossModule):
    """EM-based RL of Eqs. (11)-(14) as a TorchRL :class:`~torchrl.objectives.LossModule`.

    The loss owns the policy (non-functional: the network's own ``theta``
    parameter is updated in place, so an env using the network sees the new
    parameters immediately), an episode memory of every stored episode
    ``(theta_k, R_k)``, and a seeded ``torch.Generator`` for the exploration.

    **Update, Eq. (12)/(13).** :meth:`update` selects the ``num_best``
    (``sigma`` in Eq. (13)) highest-return episodes among *all* stored episodes
    (ties: the older episode first) and sets
    ``theta <- theta_e + sum_k (theta_k - theta_e) R_k / sum_k R_k``.

    **Loss form.** :meth:`forward` returns
    ``loss_emrl = 0.5 * || theta - stopgrad(theta_target) ||_2^2`` (a *sum*,
    not a mean), whose gradient is exactly ``theta - theta_target``; one plain
    ``torch.optim.SGD(lr=1.0)`` step (no momentum / weight decay) therefore
    gives ``theta - (theta - theta_target) = theta_target``, i.e. Eq. (12)
    (equal up to one float rounding). ``forward`` is side-effect free; call
    :meth:`post_step` after the optimiser step to do the bookkeeping
    (exploration decay, update count, :meth:`converged`) that :meth:`update`
    does by itself.

    **Memory.** A plain growing set of tensors (exposed as a
    :class:`~tensordict.TensorDict` by :attr:`memory`) rather than a
    ``ReplayBuffer``: Eq. (13) needs a deterministic scan of *all* past
    episodes, not random sampling, and a ring buffer would evict the oldest
    episodes even when they are among the best.  With ``max_episodes`` set,
    the lowest-return episodes are evicted instead, which never changes the
    update as long as ``max_episodes >= num_best``. (500+ episodes of ~100
    floats is tiny.)

    **State.** :meth:`state_dict` holds ``theta`` plus, under
    ``"_extra_state"``, the memory, the generator state (``uint8`` tensor),
    the exploration scale, the update count and the last update size -- only
    tensors and plain Python types, so ``torch.load(path)`` with the default
    ``weights_only=True`` loads it and resuming reproduces an uninterrupted run
    exactly.

    Args:
        policy: module holding the parameter vector ``theta`` (e.g. a
            :class:`~b4lc_torch.modules.CFVNetwork` or the TensorDictModule
            wrapping it).
        num_best: ``sigma`` of Eq. (13), number of best episodes used.
        explore_scale: initial std of the parameter-space exploration.
        explore_decay: multiplicative decay of the scale after each update
            (``1.0`` = constant), in ``(0, 1]``.
        min_scale: floor of the exploration scale (``> 0``).
        max_episodes: optional memory cap (``>= num_best``), ``None`` = keep all.
        memory_updates: the sampler's window: the best ``sigma`` are taken among the episodes
            stored in the last ``memory_updates`` updates only (``None``: among all past
            episodes, Eq. (13)). Beyond the paper: with noisy returns the all-time best are
            the luckiest episodes, and once they fill the ``sigma`` slots ``theta`` stops moving.
        seed: seed of the exploration generator.
        param_name: name of ``theta`` in ``policy.named_parameters()``; may be
            omitted when the policy has exactly one parameter.

    Tensordict keys (:meth:`set_keys`): ``theta`` (``[*B, n_params]``
    episode parameters) and ``episode_return`` (``[*B]`` returns).
    """

    @dataclass
    class _AcceptedKeys:
        """Configurable tensordict keys (``loss.set_keys(key_name=key_value)``).

        Attributes:
            theta (NestedKey): policy parameters ``theta_k`` used in each
                episode. Defaults to ``"theta"``.
            episode_return (NestedKey): episode return ``R(e_k)`` of Eq. (11).
                Defaults to ``"episode_return"``.
        """

        theta: NestedKey = "theta"
        episode_return: NestedKey = "episode_return"

    tensor_keys: _AcceptedKeys
    default_keys = _AcceptedKeys
    default_value_estimator = None
    out_keys = ["loss_emrl"]

    def __init__(
        self,
        policy: nn.Module,
        *,
        num_best: int = 10,
        explore_scale: float = 0.1,
        explore_decay: float = 1.0,
        min_scale: float = 1e-3,
        max_episodes: int | None = None,
        memory_updates: int | None = None,
        seed: int = 0,
        param_name: str | None = None,
    ) -> None:
        super().__init__()
        if int(num_best) < 1:
            raise ValueError(f"num_best (sigma) must be >= 1, got {num_best}.")
        if not min_scale > 0:
            raise ValueError(f"min_scale must be > 0 so exploration never collapses, got {min_scale}.")
        if not explore_scale > 0:
            raise ValueError(f"explore_scale must be > 0, got {explore_scale}.")
        if not 0 < explore_decay <= 1:
            raise ValueError(f"explore_decay must be in (0, 1], got {explore_decay}.")
        if max_episodes is not None and int(max_episodes) < int(num_best):
            raise ValueError(f"max_episodes ({max_episodes}) must be >= num_best ({num_best}).")
        if memory_updates is not None and int(memory_updates) < 1:
            raise ValueError(f"memory_updates must be >= 1 or None, got {memory_updates}.")
        self.policy = policy
        if param_name is None:
            names = [n for n, _ in policy.named_parameters()]
            if len(names) != 1:
                raise ValueError(
                    f"policy has {len(names)} parameters {names}; pass param_name= to pick theta."
                )
            param_name = names[0]
        self.param_name = param_name
        self.theta_param  # validate the name now
        self.num_best = int(num_best)
        self.initial_scale = float(explore_scale)
        self.explore_decay = float(explore_decay)
        self.min_scale = float(min_scale)
        self.max_episodes = None if max_episodes is None else int(max_episodes)
        self.memory_updates = None if memory_updates is None else int(memory_updates)
        self.seed = int(seed)

        self.generator = torch.Generator(device="cpu")
        self.generator.manual_seed(self.seed)
        self.explore_scale = max(self.initial_scale, self.min_scale)
        self.update_count = 0
        self.last_delta_inf: float | None = None
        self.delta_history: list[float] = []  # ||theta_{e+1} - theta_e||_inf of every update
        self._next_episode_id = 0
        self._theta_before_step: torch.Tensor | None = None
        self._reset_memory()
        self._set_in_keys()

    # ------------------------------------------------------------------ keys
    def _set_in_keys(self) -> None:
        self._in_keys = [self.tensor_keys.theta, self.tensor_keys.episode_return]

    @property
    def in_keys(self):
        return self._in_keys

    @in_keys.setter
    def in_keys(self, values):
        self._in_keys = values

    def make_value_estimator(self, value_type=None, **hyperparams):
        raise NotImplementedError("EM-RL is episodic (Eq. (11)); it uses no value estimator.")

    @property
    def functional(self) -> bool:
        return False

    # ----------------------------------------------------------------- theta
    @property
    def theta_param(self) -> nn.Parameter:
        """The policy parameter ``theta`` (updated in place)."""
        return self.policy.get_parameter(self.param_name)

    @property
    def n_params(self) -> int:
        return self.theta_param.numel()

    def _theta_flat(self) -> torch.Tensor:
        return self.theta_param.detach().reshape(-1)

    # ---------------------------------------------------------------- memory
    def _reset_memory(self) -> None:
        p = self.theta_param
        self._mem_theta = torch.empty(0, p.numel(), dtype=p.dtype, device=p.device)
        self._mem_return = torch.empty(0, dtype=p.dtype, device=p.device)
        self._mem_episode_id = torch.empty(0, dtype=torch.int64, device=p.device)
        self._mem_iteration = torch.empty(0, dtype=torch.int64, device=p.device)

    @property
    def num_episodes(self) -> int:
        return self._mem_return.shape[0]

    @property
    def memory(self) -> TensorDict:
        """All stored episodes as a ``TensorDict[N]`` (configured keys, plus
        ``"episode_id"`` and ``"iteration"`` = update count when stored)."""
        return TensorDict(
            {
                self.tensor_keys.theta: self._mem_theta,
                self.tensor_keys.episode_return: self._mem_return,
                "episode_id": self._mem_episode_id,
                "iteration": self._mem_iteration,
            },
            batch_size=[self.num_episodes],
            device=self._mem_theta.device,
        )

    def _read_episodes(self, theta, returns) -> tuple[torch.Tensor, torch.Tensor]:
        if isinstance(theta, TensorDictBase):
            if returns is not None:
                raise TypeError("pass either a tensordict or (theta, returns), not both.")
            td = theta
            theta = td.get(self.tensor_keys.theta)
            returns = td.get(self.tensor_keys.episode_return)
        if returns is None:
            raise TypeError("episode returns are required.")
        p = self.theta_param
        returns = torch.as_tensor(returns).to(device=p.device, dtype=p.dtype).reshape(-1)
        n = returns.numel()
        theta = torch.as_tensor(theta).detach().to(device=p.device, dtype=p.dtype)
        if theta.numel() != n * p.numel():
            raise ValueError(
                f"theta of shape {tuple(theta.shape)} does not hold {n} episodes of {p.numel()} parameters."
            )
        theta = theta.reshape(n, p.numel())
        _check_returns(returns)
        if not bool(torch.isfinite(theta).all()):
            raise ValueError("episode parameters theta must be finite.")
        return theta, returns

    def add_episodes(self, theta: torch.Tensor | TensorDictBase, returns: torch.Tensor | None = None) -> None:
        """Store episodes ``(theta_k, R_k)``: ``theta [K, n_params]`` (or
        ``[K, *theta.shape]``), ``returns [K]``; or one tensordict with the
        configured keys. Returns must be finite and strictly positive."""
        theta, returns = self._read_episodes(theta, returns)
        n = returns.numel()
        ids = torch.arange(self._next_episode_id, self._next_episode_id + n, device=returns.device)
        self._next_episode_id += n
        self._mem_theta = torch.cat([self._mem_theta, theta.clone()], 0)
        self._mem_return = torch.cat([self._mem_return, returns.clone()], 0)
        self._mem_episode_id = torch.cat([self._mem_episode_id, ids], 0)
        self._mem_iteration = torch.cat(
            [self._mem_iteration, torch.full((n,), self.update_count, dtype=torch.int64, device=ids.device)], 0
        )
        if self.max_episodes is not None and self.num_episodes > self.max_episodes:
            keep = self._best_indices(self._mem_return, self.max_episodes).sort().values
            self._mem_theta = self._mem_theta[keep]
            self._mem_return = self._mem_return[keep]
            self._mem_episode_id = self._mem_episode_id[keep]
            self._mem_iteration = self._mem_iteration[keep]

    # ----------------------------------------------------------- exploration
    def explore(self, n: int) -> torch.Tensor:
        """``n`` exploratory parameter vectors ``theta_k = theta_e + eps``,
        ``eps ~ N(0, explore_scale^2 I)``, shape ``[n, *theta.shape]``, drawn
        from the loss's own seeded generator (deterministic given ``seed``)."""
        p = self.theta_param
        eps = torch.randn((int(n), *p.shape), generator=self.generator, dtype=p.dtype)
        return p.detach().unsqueeze(0) + self.explore_scale * eps.to(p.device)

    # ---------------------------------------------------------------- update
    @staticmethod
    def _best_indices(returns: torch.Tensor, k: int) -> torch.Tensor:
        # ind(k) of Eq. (13); stable sort -> ties keep the older episode first.
        order = torch.sort(returns, descending=True, stable=True).indices
        return order[: min(k, returns.numel())]

    def _em_target(
        self, theta_mem: torch.Tensor, returns: torch.Tensor, theta_e: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Eq. (12) with the sampler of Eq. (13) over the given episodes."""
        if returns.numel() == 0:
            raise RuntimeError("EM-RL update needs at least one stored episode.")
        idx = self._best_indices(returns, self.num_best)
        r = returns[idx]
        num = ((theta_mem[idx] - theta_e) * r.unsqueeze(-1)).sum(0)  # <(theta_k - theta_e) R>_w
        den = r.sum()  # <R>_w
        return theta_e + num / den, idx

    def _finish_update(self, theta_e: torch.Tensor) -> None:
        self.last_delta_inf = float((self._theta_flat() - theta_e).abs().max().item()) if theta_e.numel() else 0.0
        self.delta_history.append(self.last_delta_inf)
        self.update_count += 1
        self.explore_scale = max(self.explore_scale * self.explore_decay, self.min_scale)

    def _window(self) -> torch.Tensor:
        """Memory indices the sampler sees: all episodes, or those of the last
        ``memory_updates`` updates (stored with ``iteration`` = the update count then)."""
        idx = torch.arange(self.num_episodes, device=self._mem_return.device)
        if self.memory_updates is None:
            return idx
        return idx[self._mem_iteration > self.update_count - self.memory_updates]

    @torch.no_grad()
    def update(self) -> TensorDict:
        """One EM-RL iteration, Eq. (12)/(13), over *all* stored episodes (or the window).

        Sets ``theta`` in place, decays the exploration scale (floored at
        ``min_scale``) and returns diagnostics.
        """
        theta_e = self._theta_flat().clone()
        window = self._window()
        target, idx = self._em_target(self._mem_theta[window], self._mem_return[window], theta_e)
        idx = window[idx]
        self.theta_param.data.copy_(target.view_as(self.theta_param))
        self._theta_before_step = None
        self._finish_update(theta_e)
        sel = self._mem_return[idx]
        return TensorDict(
            {
                "theta_prev": theta_e,
                "theta": target.clone(),
                "delta_inf": torch.tensor(self.last_delta_inf),
                "selected_index": idx,
                "selected_episode_id": self._mem_episode_id[idx],
                "selected_return": sel,
                "return_selected_mean": sel.mean(),
                "return_best": sel[0],
                "num_selected": torch.tensor(idx.numel()),
                "num_episodes": torch.tensor(self.num_episodes),
                "explore_scale": torch.tensor(self.explore_scale),
                "update_count": torch.tensor(self.update_count),
            },
            batch_size=[],
        )

    def forward(self, tensordict: TensorDictBase | None = None) -> TensorDict:
        """``loss_emrl = 0.5 * ||theta - stopgrad(theta_target)||^2``.

        ``theta_target`` is Eq. (12)/(13) computed over the episodes of
        ``tensordict`` (keys ``tensor_keys.theta`` / ``tensor_keys.episode_return``,
        any batch shape). Pass :attr:`memory` (or nothing: ``loss()``) to use
        *all* past episodes, as the paper does. The gradient is
        ``theta - theta_target``, so one ``SGD(lr=1.0)`` step reproduces
        Eq. (12). No side effects besides remembering ``theta_e`` for
        :meth:`post_step`. ``loss()`` honours ``memory_updates``.
        """
        if tensordict is None:
            window = self._window()
            theta_mem, returns = self._mem_theta[window], self._mem_return[window]
        else:
            theta_mem, returns = self._read_episodes(tensordict, None)
        theta = self.theta_param
        theta_e = theta.detach().reshape(-1).clone()
        target, idx = self._em_target(theta_mem, returns, theta_e)
        self._theta_before_step = theta_e
        diff = theta.reshape(-1) - target.detach()
        loss = 0.5 * diff.pow(2).sum()
        sel = returns[idx]
        return TensorDict(
            {
                "loss_emrl": loss,
                "delta_inf": (target - theta_e).abs().max().detach(),
                "return_selected_mean": sel.mean().detach(),
                "return_best": sel[0].detach(),
                "num_selected": torch.tensor(idx.numel()),
            },
            batch_size=[],
        )

    def post_step(self) -> None:
        """Bookkeeping after an optimiser step on ``loss_emrl`` (same as the end
        of :meth:`update`): update size for :meth:`converged`, update count and
        exploration decay."""
        if self._theta_before_step is None:
            raise RuntimeError("post_step() must follow a forward() call and an optimiser step.")
        theta_e, self._theta_before_step = self._theta_before_step, None
        self._finish_update(theta_e)

    def converged(self, tol: float, patience: int = 1) -> bool:
        """``True`` when the last ``patience`` updates each moved ``theta`` by
        less than ``tol`` in the max-norm (Algorithm 1: until
        ``theta_{e+1} = theta_e``). ``False`` before ``patience`` updates.

        Note: with the best-``sigma``-of-all sampler, ``theta_{e+1} = theta_e``
        as soon as one batch brings no episode into the best ``sigma``, so
        ``patience > 1`` guards against stopping on one unlucky batch.
        """
        if patience < 1:
            raise ValueError(f"patience must be >= 1, got {patience}.")
        recent = self.delta_history[-patience:]
        return len(recent) == patience and all(d < tol for d in recent)

    def _apply(self, fn, *args, **kwargs):
        out = super()._apply(fn, *args, **kwargs)
        # keep the episode memory on theta's device / dtype (.to(), .double(), ...)
        self._mem_theta = fn(self._mem_theta)
        self._mem_return = fn(self._mem_return)
        self._mem_episode_id = fn(self._mem_episode_id)
        self._mem_iteration = fn(self._mem_iteration)
        return out

    # ----------------------------------------------------------------- state
    def get_extra_state(self) -> dict[str, Any]:
        return {
            "memory_theta": self._mem_theta.clone(),
            "memory_return": self._mem_return.clone(),
            "memory_episode_id": self._mem_episode_id.clone(),
            "memory_iteration": self._mem_iteration.clone(),
            "generator_state": self.generator.get_state(),
            "explore_scale": float(self.explore_scale),
            "update_count": int(self.update_count),
            "last_delta_inf": self.last_delta_inf,
            "delta_history": torch.tensor(self.delta_history, dtype=torch.float64),
            "next_episode_id": int(self._next_episode_id),
        }

    def set_extra_state(self, state: dict[str, Any]) -> None:
        p = self.theta_param
        mem_theta = state["memory_theta"].to(device=p.device, dtype=p.dtype)
        if mem_theta.ndim != 2 or mem_theta.shape[1] != p.numel():
            raise ValueError(
                f"stored episode parameters have shape {tuple(mem_theta.shape)}, expected [N, {p.numel()}]."
            )
        self._mem_theta = mem_theta.clone()
        self._mem_return = state["memory_return"].to(device=p.device, dtype=p.dtype).clone()
        self._mem_episode_id = state["memory_episode_id"].to(device=p.device, dtype=torch.int64).clone()
        self._mem_iteration = state["memory_iteration"].to(device=p.device, dtype=torch.int64).clone()
        self.generator.set_state(state["generator_state"].to(dtype=torch.uint8, device="cpu"))
        self.explore_scale = float(state["explore_scale"])
        self.update_count = int(state["update_count"])
        d = state["last_delta_inf"]
        self.last_delta_inf = None if d is None else float(d)
        self.delta_history = [float(x) for x in state["delta_history"].tolist()]
        self._next_episode_id = int(state["next_episode_id"])
        self._theta_before_step = None

    def extra_repr(self) -> str:
        return (
            f"num_best={self.num_best}, explore_scale={self.explore_scale:.4g}, "
            f"min_scale={self.min_scale}, explore_decay={self.explore_decay}, "
            f"memory_updates={self.memory_updates}, "
            f"episodes={self.num_episodes}, updates={self.update_count}"
        )
