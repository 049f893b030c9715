"""B4LC: the whole control hierarchy of the paper's Fig. 1 as one stateless TensorDict module.

Locomotion modes stimulate the walking SPGs, which switch the five walking phases of each leg;
the active phases stimulate the motor patterns (feed-forward) and the reflexes (feedback), whose
torques add up at the joints. All of it runs on a batch of B robots, one tensor row per robot.
:meth:`B4LC.control_step` reads as Fig. 1: sensing (:mod:`~b4lc_torch.control.sensing`), the
SPGs (:mod:`~b4lc_torch.control.spg`), the motor patterns, then the reflexes
(:mod:`~b4lc_torch.control.reflexes`, one module each) of the hips, knees and ankles, CFV and
the holds.

The controller's memory travels in the tensordict as recurrent state under ``"b4lc"`` (read at
the root, written to ``("next", "b4lc", ...)``, primed with zeros by :meth:`B4LC.make_primer`),
so the module works at any batch size and resets with the env's partial resets.
"""
from __future__ import annotations

from pathlib import Path

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torch import nn
from torchrl.data import Composite, Unbounded
from torchrl.envs import TensorDictPrimer

from b4lc_torch.control import modes as M
from b4lc_torch.control import reflexes as R
from b4lc_torch.control import sensing
from b4lc_torch.control.motor_patterns import MotorPatterns
from b4lc_torch.control.presets import ablate, check_preset, load_config
from b4lc_torch.control.reflexes import cfv as CFV
from b4lc_torch.control.sensing import OBS_KEYS
from b4lc_torch.control.spg import StimulusPatternGenerator
from suites.readings import ANKLE_X, ANKLE_Y, KNEE

# Recurrent state: name -> (trailing shape, dtype).
STATE = {
    "mode": ((1,), torch.int64), "mode_time": ((1,), torch.float32),
    "phase": ((2,), torch.int64), "phase_time": ((2,), torch.float32),
    "leg_clock": ((2,), torch.float32),  # time since the leg's heel strike (stance) or lift-off
    "cfv_integral": ((1,), torch.float32), "cfv_hold": ((2,), torch.float32),
    "cfv_clock": ((1,), torch.float32),
    "cfv_place": ((1,), torch.float32),  # rad, the CFV's swing foot-placement offset (second output)
    "cfv_clear": ((1,), torch.float32),  # rad, the CFV's extra swing knee flexion (third output)
    "ground_pitch": ((1,), torch.float32),  # world pitch of the ground under the feet (< 0 uphill)
}
UNITS = ("leg_propel", "active_hip_swing", "lock_hip", "cfv", "initiation_push", "posture",
         "foot_placement", "knee", "ankle", "holds")


class B4LC(TensorDictModuleBase):
    """The B4LC policy. ``config`` is a preset (see ``b4lc_torch/presets/hand_tuned.yaml``).

    Reads the env observations ``OBS_KEYS`` and the state ``("b4lc", *STATE)``; writes
    ``"action"`` (joint torques), the next state, and diagnostics under ``"b4lc"``:
    ``delta_xcom`` [B, 1], ``lock_hip_torque`` [B, 2], ``("torque", unit)`` and
    ``("activity", unit)`` for every unit in ``UNITS``. Optional input
    ``("b4lc", "motor_params")`` [B, 6] overrides the motor-pattern parameters per robot.

    ``cfv`` is the Control-Forward-Velocity slot: any module ``(state [B,2,3], error [B,1],
    integral [B,1]) -> [B, 2]`` ankle torques (:mod:`~b4lc_torch.control.reflexes.cfv`: the PI
    reflex or a learned network); ``None`` switches CFV off.

    Values of the preset that ``forward`` reads (sections posture, foot_placement, knee, ankle,
    cfv, xcom) may also be ``[B, 1]`` tensors: one value per robot, e.g. to search reflex gains in
    one batched env (``scripts/tune_reflexes.py``).

    ``compile=True`` runs :meth:`control_step` through ``torch.compile``: the ~300 small tensor
    operations of one step become a few fused CPU kernels (about 20x faster for 32 robots, after
    a one-off compilation of about 30 s per batch size; needs a C++ compiler).
    """

    def __init__(self, config: dict, cfv: nn.Module | None = None, compile: bool = False):
        super().__init__()
        check_preset(config)
        self.config = config
        self.dt = float(config["control_timestep"])
        self.v_ref = float(config["v_ref"])
        self.contact_force = float(config["contact_force"])
        self.spg = StimulusPatternGenerator(config["modes"], config["phases"],
                                            config["motor_patterns"]["ahs_duration"], self.dt)
        self.modes = self.spg.modes
        self.motor_patterns = MotorPatterns(**config["motor_patterns"])
        self.cfv = cfv
        self.cfv_period = float(config["cfv"]["update_period"])
        self.register_buffer("side", torch.tensor([1.0, -1.0]))  # +y is outward for the left leg
        self.in_keys = list(OBS_KEYS) + [("b4lc", k) for k in STATE]
        self.out_keys = (["action"] + [("next", "b4lc", k) for k in STATE]
                         + [("b4lc", "delta_xcom"), ("b4lc", "lock_hip_torque")]
                         + [("b4lc", g, u) for g in ("torque", "activity") for u in UNITS])
        self._step = torch.compile(self.control_step, dynamic=False) if compile else self.control_step

    # -- recurrent state ----------------------------------------------------------------------

    @staticmethod
    def state_spec(batch_size: torch.Size | tuple = ()) -> Composite:
        """Spec of the recurrent state, for a ``TensorDictPrimer``."""
        batch_size = torch.Size(batch_size)
        return Composite({"b4lc": Composite(
            {k: Unbounded(shape=(*batch_size, *s), dtype=d) for k, (s, d) in STATE.items()},
            shape=batch_size)}, shape=batch_size)

    def make_primer(self) -> TensorDictPrimer:
        """A transform that adds the zero (standing) controller state at every (partial) reset."""
        return TensorDictPrimer(self.state_spec(), reset_key="_reset", expand_specs=True)

    # -- control step -------------------------------------------------------------------------

    def forward(self, td: TensorDictBase) -> TensorDictBase:
        if td.get(("b4lc", "mode"), None) is None:
            raise KeyError('B4LC: the tensordict has no controller state ("b4lc", "mode"): add the primer, '
                           'TransformedEnv(env, policy.make_primer()), or set '
                           'policy.state_spec(env.batch_size).zero() into the reset tensordict')
        return self._write(td, self._step(self._read(td)))

    @staticmethod
    def _read(td: TensorDictBase) -> dict:
        """The inputs of :meth:`control_step` as plain dicts of tensors: the compiled graph then
        reads and returns tensors only, and no tensordict writes are replayed after it."""
        params = td.get(("b4lc", "motor_params"), None)
        return {"obs": {k: td.get(k) for k in OBS_KEYS}, "state": {k: td.get(("b4lc", k)) for k in STATE},
                **({} if params is None else {"motor_params": params})}

    @staticmethod
    def _write(td: TensorDictBase, out: dict) -> TensorDictBase:
        """``td`` with the outputs of :meth:`control_step` under the keys of ``out_keys``: each group
        (next state, torques, activities) goes in as one tensordict, not leaf by leaf (37 nested
        ``set`` calls cost about as much as the compiled step itself)."""
        def group(entries: dict) -> TensorDict:  # every entry is a fresh [B, ...] tensor of td's device
            return TensorDict._new_unsafe(entries, batch_size=td.batch_size, device=td.device, nested=False)

        td.set("action", out["action"])
        td.set(("next", "b4lc"), group(out["next"]))
        b4lc = td.get("b4lc")
        for k in ("delta_xcom", "lock_hip_torque"):
            b4lc.set(k, out[k])
        for g in ("torque", "activity"):
            b4lc.set(g, group(out[g]))
        return td

    def control_step(self, x: dict) -> dict:
        """One control step of every robot (what ``forward`` runs, compiled or not) on the
        inputs of :meth:`_read`: ``x["obs"]`` the observations, ``x["state"]`` the controller
        state, optional ``x["motor_params"]``. Returns ``"action"``, the next state under
        ``"next"``, ``"delta_xcom"``, ``"lock_hip_torque"`` and the per-unit ``"torque"`` and
        ``"activity"``."""
        c, s = self.config, x["state"]
        r = sensing.read(x["obs"], self.contact_force)
        # The supporting foot (legs in weight acceptance / stabilization) and the swing target.
        lead = sensing.support_share(s["phase"])
        foot_f = (lead * r["feet_f"]).sum(-1, keepdim=True)
        cyclic_before = (s["mode"] == M.CYCLIC_WALKING).float()
        swing_target = R.sagittal_target(r, foot_f, s, cyclic_before, c["foot_placement"])
        g = self.spg(s, r, swing_target)  # modes, walking phases and what they stimulate
        tau_lp, tau_ahs = self.motor_patterns.stimulated(g["pr"], g["swing"], g["phase_time"], g["leg_clock"],
                                                         x.get("motor_params"))
        hip = self._hips(r, g, swing_target, tau_ahs)
        tau_knee = R.knee_reflex(g["wa"], g["pr"], g["ls"], g["hs"], g["leg_clock"], r["leg_q"][..., KNEE],
                                 r["leg_qd"][..., KNEE], c["knee"], s["ground_pitch"], s["cfv_clear"])
        ground = sensing.ground_pitch(r["force"], r["foot_pitch"], s["ground_pitch"], self.contact_force, self.dt)
        cfv = CFV.control_forward_velocity(self.cfv, s, r, g, lead, v_ref=self.v_ref, period=self.cfv_period,
                                           step_duration=c["xcom"]["step_duration"], dt=self.dt)
        ankle = self._ankles(r, g, cfv["ground_share"])
        ankle_y = ankle["y"] + tau_lp + cfv["tau"] + ankle["push"]
        legs = torch.stack([hip["hips"][..., 0] + ankle["balance_x"], hip["hips"][..., 1], hip["hips"][..., 2],
                            tau_knee, ankle_y, ankle["x"]], -1)
        ho = c["holds"]
        holds = R.hold_control(r["q"][:, 12:] - r["q"].new_tensor(ho["posture"]), r["qd"][:, 12:], ho)
        B = r["q"].shape[0]
        # ΔXcom relative to the supporting foot (Xcom Correction); rewards and fitness read it.
        delta_xcom = R.xcom_correction(r["xcom_f"][:, None] - foot_f, (lead * cfv["progress"]).sum(-1, keepdim=True),
                                       self.v_ref, c["xcom"]["step_duration"])
        new_state = {**{k: g[k] for k in ("mode", "mode_time", "phase", "phase_time", "leg_clock")},
                     **{k: cfv[k] for k in ("cfv_integral", "cfv_clock", *CFV.HELD)}, "ground_pitch": ground}
        ones = torch.ones_like(r["thigh"])
        torques = {"leg_propel": tau_lp, "active_hip_swing": torch.where(g["ls"], tau_ahs, 0 * tau_ahs),
                   "lock_hip": hip["lock_hip"], "cfv": cfv["tau"], "posture": hip["posture"],
                   "foot_placement": hip["free"], "initiation_push": ankle["push"], "knee": tau_knee,
                   "ankle": torch.stack([ankle_y - tau_lp - cfv["tau"] - ankle["push"], ankle["x"]], -1),
                   "holds": holds}
        activity = {"leg_propel": g["pr"].float(), "active_hip_swing": (g["ls"] & (tau_ahs != 0)).float(),
                    "lock_hip": g["hs"].float(),
                    "cfv": (cfv["ground_share"] > 0).float() * g["cyclic"] * (self.cfv is not None),
                    "initiation_push": (ankle["push"] != 0).float(), "posture": hip["weight"],
                    "foot_placement": g["swing"].float(), "knee": ones, "ankle": ones, "holds": ones[:, :1]}
        return {"action": torch.cat([legs.reshape(B, 12), holds], -1), "next": new_state,
                "delta_xcom": delta_xcom, "lock_hip_torque": hip["lock_hip"],
                "torque": {u: torques[u] for u in UNITS}, "activity": {u: activity[u] for u in UNITS}}

    def _hips(self, r: dict, g: dict, swing_target: torch.Tensor, tau_ahs: torch.Tensor) -> dict:
        """The hip reflexes: the swing leg's sagittal hip (Active Hip Swing guided to the target,
        Lock Hip), its lateral foot placement and yaw, and the trunk posture through the
        supporting hips. ``hips`` [B, 2, 3] (hip_x, hip_z, hip_y) is their sum."""
        fp, po = self.config["foot_placement"], self.config["posture"]
        swing_hip_y, tau_lh = R.swing_hip(g["ls"], g["hs"], tau_ahs, swing_target, r["thigh"], r["thigh_rate"], fp,
                                          g["phase_time"])
        swing_hip_x = R.lateral_foot_placement(g["swing"], r["xcom_l"][:, None], self.side, r["vel_l"][:, None],
                                               r["feet_l"], r["foot_vel_l"], fp)
        swing_hip_z = R.hip_yaw(g["swing"] | g["pr"], r["leg_q"], r["leg_qd"], fp)
        support, weight = R.support_weights(g["stance"], g["pr"], r["contact"])
        trunk = R.trunk_posture(r["pitch"], r["roll"], r["yaw"], r["rate"], po["pitch_ref"], po)  # [B, 3]
        free = torch.stack([swing_hip_x, swing_hip_z, swing_hip_y], -1)  # [B, 2, 3]
        posture = R.posture_torques(trunk, free, support, weight)
        return {"hips": posture + free, "posture": posture, "free": free, "lock_hip": tau_lh, "weight": weight}

    def _ankles(self, r: dict, g: dict, ground_share: torch.Tensor) -> dict:
        """The ankle reflexes: swing foot pitch and stance compliance with, both feet down
        (standing, the weight shift of walking initiation), the standing balance on the XcoM
        (``y`` sagittal, ``balance_x`` its frontal hip part), the level sole (``x``) and the
        initiation push (``push``): ankle dorsi-flexion moves the centre of pressure behind the
        CoM so that the body falls forward into the first step (the tibialis anterior burst of
        human gait initiation)."""
        an, mode_time = self.config["ankle"], g["mode_time"]
        double = (g["wa"].all(-1, keepdim=True) & (g["cyclic"] == 0)).float()
        # Initiation targets are ramped in over the first half of the weight shift (a step change
        # throws the robot), the second half lets the body settle over the stance foot.
        initiating = g["initiation"].float() * (2 * mode_time / self.modes.shift_time).clamp(0, 1)
        balance_y, balance_x = R.standing_balance(double, initiating, r["feet_f"], r["feet_l"], r["xcom_f"][:, None],
                                                  r["xcom_l"][:, None], self.modes.stance_leg, an)
        ankle_y = R.ankle_reflex(g["swing"], g["st"], g["pr"], r["foot_pitch"], r["foot_rate"],
                                 r["leg_q"][..., ANKLE_Y], r["leg_qd"][..., ANKLE_Y], an) + balance_y
        ankle_x = R.foot_roll(r["side_angle"], r["side_rate"], r["leg_q"][..., ANKLE_X], r["leg_qd"][..., ANKLE_X], an)
        push = an["initiation_torque"] * ground_share * g["initiation"].float()
        return {"y": ankle_y, "x": ankle_x, "balance_x": balance_x, "push": push}


def load_controller(preset: str | Path = "hand_tuned", cfv: str | Path | None = None,
                    compile: bool = False, ablate_units=()) -> B4LC:
    """The B4LC policy of a preset name or YAML path; ``cfv`` overrides the preset's CFV kind
    (:func:`~b4lc_torch.control.reflexes.cfv.make_cfv`), ``compile`` runs it through
    ``torch.compile`` (see :class:`B4LC`), ``ablate_units`` switches motor patterns off
    (:func:`~b4lc_torch.control.presets.ablate`)."""
    config = ablate(load_config(preset), ablate_units)
    return B4LC(config, cfv=CFV.make_cfv(config, cfv), compile=compile)
