"""The CFV learning problem of the paper (Sec. IV-C) as a TorchRL env: one step = one CFV decision.

:class:`ReflexEnv` runs B4LC on a :class:`~b4lc_torch.envs.BipedEnv` with the controller's CFV
slot fed by the env's action. A step starts at a CFV decision of cyclic walking (every
``cfv.update_period``, 25 ms), applies the action there, as the controller's CFV module would,
holds it, and simulates the control steps (2 ms) up to the robot's next decision; a reset
simulates standing and walking initiation up to the first decision. So any TorchRL objective
sees the reflex problem of EM-RL:

* observation ``"cfv_state"`` ``[N, 2, 3]``: the CFV state ``s`` of Eq. (10) per leg (CoM
  position relative to the foot, CoM velocity, stance progress), what the CFV slot is called
  with at the decision; ``"walking_steps"`` ``[N, 1]``: walking steps so far;
* action ``[N, 2]``: the two ankle CFV torques (N m), bounded by ``max_torque`` (values outside
  are clipped);
* reward: Eq. (14), ``r = exp(-k |ΔXcom|)`` at the 25 ms samples of the episode
  (:func:`~b4lc_torch.metrics.xcom_rewards`) summed over the step's control steps;
* ``terminated`` at a fall (or stall, diverging physics), ``truncated`` after ``steps`` walking
  steps or ``time_limit`` s.

Robots are independent: each steps until its own next decision (the others wait, see
:meth:`BipedEnv.step_robots`), and partial resets restart only the robots asked for.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from b4lc_torch.control.controller import B4LC
from b4lc_torch.control.modes import CYCLIC_WALKING
from b4lc_torch.control.presets import load_config
from b4lc_torch.control.reflexes.cfv import HeldAction
from b4lc_torch.envs.batched import BipedEnv
from b4lc_torch.metrics.emrl_return import reward_from_xcom
from b4lc_torch.metrics.episode import sample_stride
from b4lc_torch.rollout import advance, hold_state

__all__ = ["ReflexEnv", "make_reflex_env", "MAX_RESETS"]

#: Resets in a row of a robot whose episode ends before its first CFV decision (a fall during
#: walking initiation) before the env gives up.
MAX_RESETS = 10


class ReflexEnv(EnvBase):
    """``batch_size=[num_envs]`` env of CFV decisions (see the module docstring).

    Args:
        task: ``BipedEnv`` task (``"rough"``, ``"walk"``, ``"slope"``).
        num_envs: robots N; robot i seeded ``seed + i``.
        seed: env seed.
        controller: the rest of B4LC: a preset name or YAML path, a preset dict, or a
            :class:`B4LC` (its preset is used; its own CFV module is not).
        max_torque: action bound (N m); default the preset's ``cfv.max_torque``.
        reward_gain: ``k`` of Eq. (14).
        steps: walking steps that end an episode (``truncated``), at least 2.
        time_limit: seconds after which an episode is truncated (safety net).
        compile_controller: ``torch.compile`` the controller (see :class:`B4LC`; ``compile`` is
            taken by TorchRL: it compiles the whole env).
        **task_kwargs: ``BipedEnv`` arguments (``max_height``, ``density``, ``num_threads``...).

    The controller holds no CFV torque before an episode's first decision: during standing
    and walking initiation the CFV torque is not applied anyway, and up to the first decision
    of cyclic walking (< 25 ms) this env applies none, where the controller with a CFV module
    holds that module's output at the last decision of walking initiation. From the first
    decision on, the action ``a = cfv(s)`` of a deterministic policy drives the robot exactly
    as ``B4LC(config, cfv=...)`` does. The episode's rewards sum to its EM-RL return
    (:func:`~b4lc_torch.metrics.emrl_return.xcom_return`) less the samples before the first decision.
    """

    def __init__(self, task: str = "rough", num_envs: int = 1, seed: int = 0,
                 controller: str | Path | dict | B4LC = "hand_tuned", *, max_torque: float | None = None,
                 reward_gain: float = 3.0, steps: int = 30, time_limit: float = 25.0,
                 compile_controller: bool = False, device: str = "cpu", **task_kwargs):
        config = controller.config if isinstance(controller, B4LC) else (
            controller if isinstance(controller, dict) else load_config(controller))
        self.max_torque = float(config["cfv"]["max_torque"] if max_torque is None else max_torque)
        if not self.max_torque > 0:
            raise ValueError(f"max_torque must be > 0, got {self.max_torque}")
        if not reward_gain > 0:
            raise ValueError(f"reward_gain must be > 0, got {reward_gain}")
        if steps < 2:
            raise ValueError(f"steps must be >= 2 (the first walking step starts cyclic walking), got {steps}")
        super().__init__(device=device, batch_size=torch.Size([num_envs]))
        self.slot = HeldAction(num_envs)
        self.controller = B4LC(config, cfv=self.slot, compile=compile_controller)
        self.base = BipedEnv(task, num_envs, seed, control_timestep=self.controller.dt,
                             time_limit=time_limit, step_limit=steps, **task_kwargs)
        self.reward_gain, self.stride = float(reward_gain), sample_stride(self.controller.dt)
        self._rows = np.zeros(num_envs, dtype=np.int64)  # control steps since the reset
        self._root: TensorDictBase | None = None  # the controller's input at each robot's next step
        self._make_specs()

    def _make_specs(self) -> None:
        shape, m = self.batch_size, self.max_torque
        self.observation_spec = Composite(cfv_state=Unbounded(shape=(*shape, 2, 3), dtype=torch.float32),
                                          walking_steps=Unbounded(shape=(*shape, 1), dtype=torch.float32),
                                          shape=shape)
        self.action_spec = Bounded(-m, m, shape=(*shape, 2), dtype=torch.float32)
        self.reward_spec = Unbounded(shape=(*shape, 1), dtype=torch.float32)
        done = Categorical(2, shape=(*shape, 1), dtype=torch.bool)
        self.done_spec = Composite(done=done, terminated=done.clone(), truncated=done.clone(), shape=shape)

    def _walk(self, walking: np.ndarray, acting: bool) -> tuple[torch.Tensor, TensorDictBase]:
        """Control steps of the robots in ``walking`` until each reaches its next CFV decision
        in cyclic walking (where it waits, its root holding that step's input) or ends its
        episode. ``acting``: they stand at a decision, whose action is applied by the first
        control step. Returns the Eq. (14) reward ``[N]`` summed over the steps and the base
        env's last output."""
        walking = walking.copy()
        reward = torch.zeros(self.batch_size[0])
        out, first = None, acting
        while True:
            td = self.controller(self._root)
            if not first:
                nxt = td.get("next")
                decision = ((nxt.get(("b4lc", "cfv_clock")) == 0)
                            & (nxt.get(("b4lc", "mode")) == CYCLIC_WALKING)).squeeze(-1).numpy()
                walking &= ~decision
            first = False
            if not walking.any():
                return reward, self.base.step_robots(td.get("action"), walking) if out is None else out
            row, self._root = advance(self.base, td, walking)
            out = row.get("next")
            sample = torch.from_numpy(walking & (self._rows % self.stride == 0))
            r = reward_from_xcom(td.get(("b4lc", "delta_xcom")).squeeze(-1), self.reward_gain)
            reward += torch.where(sample, r, torch.zeros_like(r))
            self._rows[walking] += 1
            walking &= ~out.get("done").squeeze(-1).numpy()

    def _output(self, base: TensorDictBase) -> TensorDict:
        return TensorDict({"cfv_state": self.slot.state.clone(), "walking_steps": base.get("step_count"),
                           **{k: base.get(k).clone() for k in ("done", "terminated", "truncated")}},
                          batch_size=self.batch_size)

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        with torch.no_grad():
            self.slot.action.copy_(tensordict.get("action").clamp(-self.max_torque, self.max_torque))
            reward, base = self._walk(~self.base._ended, acting=True)
        out = self._output(base)
        out.set("reward", reward[:, None])
        return out

    def _reset(self, tensordict: TensorDictBase | None = None) -> TensorDictBase:
        n = self.batch_size[0]
        mask = None if tensordict is None else tensordict.get("_reset", None)
        mask = np.ones(n, bool) if mask is None or self._root is None else mask.reshape(-1).numpy().copy()
        with torch.no_grad():
            for _ in range(MAX_RESETS):
                obs = self.base._reset(TensorDict({"_reset": torch.from_numpy(mask)}, batch_size=[n]))
                fresh = torch.from_numpy(mask)
                zero = B4LC.state_spec(self.batch_size).zero().get("b4lc")
                state = zero if self._root is None else hold_state(fresh, zero, self._root.get("b4lc"))
                self._root = obs.set("b4lc", state)
                self.slot.action[fresh] = 0.0
                self._rows[mask] = 0
                _, base = self._walk(mask, acting=False)
                mask = mask & self.base._ended
                if not mask.any():
                    out = self._output(base)
                    out.update({k: torch.zeros(n, 1, dtype=torch.bool) for k in ("done", "terminated", "truncated")})
                    return out
        raise RuntimeError(f"robots {np.flatnonzero(mask).tolist()}: every one of {MAX_RESETS} episodes "
                           f"ended before the first CFV decision of cyclic walking (a fall during walking "
                           f"initiation, or a time_limit shorter than it); check the controller preset")

    def runtime_state(self) -> dict:
        """The base env's :meth:`BipedEnv.runtime_state`, the controller's state at each
        robot's next step, the held actions and the control steps since each reset."""
        if self._root is None:
            raise RuntimeError("ReflexEnv.runtime_state: the env was never reset")
        return {"base": self.base.runtime_state(), "root": self._root.to_dict(),
                "rows": torch.from_numpy(self._rows.copy()),
                "slot": {k: v.clone() for k, v in self.slot.state_dict().items()}}

    def load_runtime_state(self, state: dict) -> None:
        """Restore :meth:`runtime_state` (of an env built with the same arguments)."""
        self.base.load_runtime_state(state["base"])
        self._root = TensorDict.from_dict(state["root"], batch_size=self.batch_size)
        self._rows[:] = state["rows"].numpy()
        self.slot.load_state_dict(state["slot"])

    def _set_seed(self, seed: int | None) -> None:
        self.base._set_seed(seed)

    def close(self, *, raise_if_closed: bool = True) -> None:
        self.base.close(raise_if_closed=raise_if_closed)
        super().close(raise_if_closed=raise_if_closed)


def make_reflex_env(task: str = "rough", num_envs: int = 1, seed: int = 0,
                    controller: str | Path | dict | B4LC = "hand_tuned", **kwargs) -> ReflexEnv:
    """``ReflexEnv(task, num_envs, seed, controller, **kwargs)``: the CFV decisions of N robots
    as one TorchRL env."""
    return ReflexEnv(task=task, num_envs=num_envs, seed=seed, controller=controller, **kwargs)
