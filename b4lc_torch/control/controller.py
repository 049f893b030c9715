"""B4LC: the whole control hierarchy of the paper's Fig. 1 as one stateless TensorDict module.

Locomotion modes stimulate the walking SPGs, which switch the five walking phases of each leg;
the active phases stimulate the motor patterns (feed-forward) and the reflexes (feedback), whose
torques add up at the joints. All of it runs on a batch of B robots, one tensor row per robot.

The controller's memory travels in the tensordict as recurrent state under ``"b4lc"`` (read at
the root, written to ``("next", "b4lc", ...)``, primed with zeros by :meth:`B4LC.make_primer`),
so the module works at any batch size and resets with the env's partial resets.
"""
from __future__ import annotations

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torch import nn
from torchrl.data import Composite, Unbounded
from torchrl.envs import TensorDictPrimer

from b4lc_torch.control import modes as M
from b4lc_torch.control import phases as P
from b4lc_torch.control import reflexes as R
from b4lc_torch.control.motor_patterns import MotorPatterns
from suites.readings import ANKLE_X, ANKLE_Y, HIP_X, HIP_Y, HIP_Z, KNEE

# Recurrent state: name -> (trailing shape, dtype).
STATE = {
    "mode": ((1,), torch.int64), "mode_time": ((1,), torch.float32),
    "phase": ((2,), torch.int64), "phase_time": ((2,), torch.float32),
    "leg_clock": ((2,), torch.float32),  # time since the leg's heel strike (stance) or lift-off
    "cfv_integral": ((1,), torch.float32), "cfv_hold": ((2,), torch.float32),
    "cfv_clock": ((1,), torch.float32),
    "cfv_place": ((1,), torch.float32),  # rad, the CFV's swing foot-placement offset (second output)
    "cfv_clear": ((1,), torch.float32),  # rad, the CFV's extra swing knee flexion (third output)
    "cfv_hip": ((1,), torch.float32),  # rad, the CFV's extra swing thigh flexion (fourth output)
    "ground_pitch": ((1,), torch.float32),  # world pitch of the ground under the feet (< 0 uphill)
}
# Time constant (s) of the ground-pitch estimate from the soles lying flat on the ground.
GROUND_TAU = 0.1
OBS_KEYS = ("joint_pos", "joint_vel", "pelvis_rpy", "pelvis_angvel", "com", "com_vel", "xcom",
            "foot_pos", "foot_vel", "foot_force")
#: The keys of a preset, per section: required, and optional ones (``None`` switches them off).
PRESET_KEYS = {
    None: ("control_timestep", "v_ref", "contact_force", "modes", "phases", "motor_patterns", "posture",
           "foot_placement", "knee", "ankle", "cfv", "xcom", "holds"),
    "modes": ("standing_time", "shift_time", "first_swing_leg"),
    "phases": ("propel_angle", "max_propulsion", "min_swing", "lock_margin", "landing_offset", "max_swing"),
    "motor_patterns": ("params", "lp_duration", "ahs_duration", "lp_max_torque", "ahs_max_torque"),
    "posture": ("pitch_ref", "kp_pitch", "kd_pitch", "kp_roll", "kd_roll", "kp_yaw", "kd_yaw"),
    "foot_placement": ("theta0", "start_theta0", "ramp_time", "c_d", "c_v", "kp", "kd", "clearance_angle",
                       "kp_swing", "kd_swing", "lat_offset", "lat_c_v", "kp_lat", "kd_lat", "kp_yaw", "kd_yaw"),
    "knee": ("acceptance_angle", "stance_angle", "kp_stance", "kd_stance", "propel_angle", "kp_propel",
             "swing_angle", "kp_swing", "kd_swing", "extend_after", "extend_ramp", "landing_angle",
             "kp_extend", "kd_extend"),
    "ankle": ("swing_foot_pitch", "kp_swing", "kd_swing", "kp_stance", "kd_stance", "kp_roll", "kd_roll",
              "standing_gain", "lateral_gain", "standing_offset", "initiation_lean", "weight_shift",
              "initiation_torque"),
    "cfv": ("kind", "kp", "ki", "max_torque", "update_period"),
    "xcom": ("step_duration",),
    "holds": ("posture", "kp_abdomen", "kd_abdomen", "kp_arm", "kd_arm"),
}
OPTIONAL_KEYS = {"phases": ("min_double_support",), "knee": ("extend_thigh", "c_ground"),
                 "foot_placement": ("c_ground", "retraction", "max_angle"), "posture": ("c_ground",),
                 "ankle": ("c_ground", "stance_angle", "propel_angle", "kp_propel")}


def check_preset(config: dict) -> None:
    """Raise ``ValueError`` naming the first missing or unknown key of a preset (e.g. a typo)."""
    if not isinstance(config, dict):
        raise ValueError(f"controller preset: expected a mapping, got {type(config).__name__}")
    for section, keys in PRESET_KEYS.items():
        values = config if section is None else config.get(section)
        where = "" if section is None else f"{section}."
        if not isinstance(values, dict):
            raise ValueError(f"controller preset: section {section!r} must be a mapping")
        allowed = set(keys) | set(OPTIONAL_KEYS.get(section, ()))
        for k in keys:
            if k not in values:
                raise ValueError(f"controller preset: missing key {where}{k}")
        for k in values:
            if k not in allowed:
                raise ValueError(f"controller preset: unknown key {where}{k} (known: {', '.join(sorted(allowed))})")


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
    integral [B,1]) -> [B, 2]`` ankle torques, e.g. :class:`~b4lc_torch.control.reflexes.PICFV`
    or a learned network; ``None`` switches CFV off.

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
        self.modes = M.LocomotionModes(**config["modes"])
        self.phases = P.WalkingPhases(**config["phases"],
                                      swing_duration=config["motor_patterns"]["ahs_duration"])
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

    @staticmethod
    def _cfv_outputs(out: torch.Tensor, lead: torch.Tensor, cyclic: torch.Tensor
                     ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
        """The CFV slot's output split into ankle torques ``[B, 2]``, the swing foot-placement
        offset ``[B, 1]`` (rad, added to ``theta0``), the swing knee's extra flexion ``[B, 1]``
        (rad, added to ``knee.swing_angle``) and the swing thigh's extra flexion ``[B, 1]`` (rad,
        added to ``foot_placement.clearance_angle``): a slot with 2-4 outputs per leg,
        ``[B, 2, n]``, sets the swing values it has from the supporting legs' (``lead``) values, in
        cyclic walking only; an ankle-only slot (``[B, 2]``, the paper) leaves the swing leg alone."""
        swing = out.new_zeros(out.shape[0], 3)
        if out.dim() == 2:
            return out, swing[:, :1], swing[:, 1:2], swing[:, 2:]
        n = out.shape[-1] - 1
        swing[:, :n] = (lead[..., None] * out[..., 1:]).sum(1) * cyclic  # [B, outputs - 1]
        return out[..., 0], swing[:, :1], swing[:, 1:2], swing[:, 2:]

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
        c, dt = self.config, self.dt
        obs, s = x["obs"], x["state"]
        q, qd = obs["joint_pos"], obs["joint_vel"]
        B = q.shape[0]
        leg_q, leg_qd = q[:, :12].view(B, 2, 6), qd[:, :12].view(B, 2, 6)
        rpy, angvel = obs["pelvis_rpy"], obs["pelvis_angvel"]
        roll, pitch, yaw = rpy[:, 0:1], rpy[:, 1:2], rpy[:, 2:3]
        cy, sy = torch.cos(yaw), torch.sin(yaw)
        # World angular velocity and horizontal vectors in the heading (yaw) frame.
        rate = torch.cat([cy * angvel[:, 0:1] + sy * angvel[:, 1:2],
                          -sy * angvel[:, 0:1] + cy * angvel[:, 1:2], angvel[:, 2:3]], -1)
        feet = obs["foot_pos"].view(B, 2, 3)
        com, com_vel, xcom = obs["com"], obs["com_vel"], obs["xcom"]

        def heading(v):  # [..., 3] -> (forward, lateral) components in the heading frame
            c_, s_ = (cy[:, 0], sy[:, 0]) if v.dim() == 2 else (cy, sy)
            return c_ * v[..., 0] + s_ * v[..., 1], -s_ * v[..., 0] + c_ * v[..., 1]

        feet_f, feet_l = heading(feet)                       # [B, 2]
        com_f, _ = heading(com)
        vel_f, vel_l = heading(com_vel)
        xcom_f, xcom_l = heading(xcom)
        force = obs["foot_force"].view(B, 2, 2)
        load = force.sum(-1)
        contact = load > self.contact_force
        thigh = pitch + leg_q[..., HIP_Y]                    # [B, 2]
        thigh_rate = rate[:, 1:2] + leg_qd[..., HIP_Y]
        side_angle = roll + leg_q[..., HIP_X]
        side_rate = rate[:, 0:1] + leg_qd[..., HIP_X]

        # The supporting foot: legs in weight acceptance / stabilization (both when standing).
        phase = s["phase"]
        support = P.in_stance(phase).float()
        n_support = support.sum(-1, keepdim=True)
        lead = torch.where(n_support > 0, support / n_support.clamp_min(1), torch.full_like(support, 0.5))
        foot_f = (lead * feet_f).sum(-1, keepdim=True)
        fp = c["foot_placement"]
        # Long first steps: theta0 ramps from its start value to the cyclic one over ``ramp_time``
        # of cyclic walking (the short steps of fast walking would topple a slow robot).
        cyclic = (s["mode"] == M.CYCLIC_WALKING).float()
        ramp = 1.0 - cyclic * (s["mode_time"] / fp["ramp_time"]).clamp(0, 1)
        theta0 = fp["theta0"] + (fp["start_theta0"] - fp["theta0"]) * ramp + s["cfv_place"]
        if fp.get("c_ground") is not None:
            # Uphill the swing foot meets the ground early, short of its target, and the body
            # speeds up over it: place it further forward by c_ground rad per rad of incline.
            theta0 = theta0 - fp["c_ground"] * s["ground_pitch"]
        swing_target = R.foot_placement_target(theta0, fp["c_d"], fp["c_v"], com_f[:, None] - foot_f,
                                               vel_f[:, None], fp.get("max_angle"))  # [B, 1]

        # -- locomotion modes, SPGs and walking phases --------------------------------------
        next_phase = self.phases(phase, s["phase_time"], s["leg_clock"], contact, thigh, swing_target,
                                 feet_f - com_f[:, None])
        mode, next_phase = self.modes(s["mode"][:, 0], s["mode_time"][:, 0], phase, next_phase)
        mode = mode[:, None]
        changed = next_phase != phase
        phase_time = torch.where(changed, torch.zeros_like(s["phase_time"]), s["phase_time"] + dt)
        restart = changed & ((next_phase == P.WEIGHT_ACCEPTANCE) | (next_phase == P.LEG_SWING))
        leg_clock = torch.where(restart, torch.zeros_like(phase_time), s["leg_clock"] + dt)
        mode_time = torch.where(mode != s["mode"], torch.zeros_like(s["mode_time"]), s["mode_time"] + dt)
        phase = next_phase
        standing = mode == M.STANDING
        walking = ~standing
        wa, pr, st = phase == P.WEIGHT_ACCEPTANCE, phase == P.PROPULSION, phase == P.STABILIZATION
        ls, hs = phase == P.LEG_SWING, phase == P.HEEL_STRIKE
        stance, swing = wa | st, ls | hs
        # Supporting legs share the trunk posture torque; without one, a propelling leg on the
        # ground takes it over.
        support = torch.where(stance.any(-1, keepdim=True), stance, pr & contact).float()
        weight = support / support.sum(-1, keepdim=True).clamp_min(1)

        # -- motor patterns (feed-forward) ----------------------------------------------------
        params = x.get("motor_params")
        t_lp = torch.where(pr, phase_time, torch.full_like(phase_time, -1.0))
        t_ahs = torch.where(swing, leg_clock, torch.full_like(leg_clock, -1.0))
        tau_lp, tau_ahs = self.motor_patterns(t_lp, t_ahs, params)

        # -- reflexes (feedback) --------------------------------------------------------------
        # Swing leg: Active Hip Swing, guidance and Lock Hip (sagittal), foot placement (lateral).
        swing_hip_y, tau_lh = R.swing_hip(ls, hs, tau_ahs, swing_target, thigh, thigh_rate, fp, phase_time,
                                          s["cfv_hip"])
        foot_vel_l = heading(obs["foot_vel"].view(B, 2, 3))[1]
        swing_hip_x = R.lateral_foot_placement(swing, xcom_l[:, None], self.side, vel_l[:, None], feet_l,
                                               foot_vel_l, fp)
        swing_hip_z = torch.where(swing | pr, R.pd(fp["kp_yaw"], fp["kd_yaw"], -leg_q[..., HIP_Z],
                                                   leg_qd[..., HIP_Z]), torch.zeros_like(thigh))
        # Trunk posture through the supporting hips, cancelling the other hips' reaction torques.
        po = c["posture"]
        # Uphill the trunk leans forward by posture.c_ground rad per rad of incline (and back downhill).
        pitch_ref = po["pitch_ref"] if po.get("c_ground") is None else po["pitch_ref"] - po["c_ground"] * s["ground_pitch"]
        trunk = R.trunk_posture(pitch, roll, yaw, rate, pitch_ref, po)   # [B, 3]
        free = torch.stack([swing_hip_x, swing_hip_z, swing_hip_y], -1)                   # [B, 2, 3]
        posture = weight[..., None] * (trunk[:, None, :] - (free * (1 - support)[..., None]).sum(1, keepdim=True))
        hips = posture + free                                                              # [B, 2, 3]

        tau_knee = R.knee_reflex(wa, pr, ls, hs, leg_clock, thigh, swing_target, leg_q[..., KNEE],
                                 leg_qd[..., KNEE], c["knee"], s["ground_pitch"], s["cfv_clear"])

        # Ankles: swing foot pitch and stance compliance, soles kept level; with both feet down
        # (standing, the weight shift of walking initiation) the standing balance on the XcoM.
        an = c["ankle"]
        foot_pitch = thigh + leg_q[..., KNEE] + leg_q[..., ANKLE_Y]
        foot_rate = thigh_rate + leg_qd[..., KNEE] + leg_qd[..., ANKLE_Y]
        # The ground the robot stands on: a sole loaded at heel and toe lies on it.
        flat = (force > 0.5 * self.contact_force).all(-1).float()
        n_flat = flat.sum(-1, keepdim=True)
        measured = (flat * foot_pitch).sum(-1, keepdim=True) / n_flat.clamp_min(1)
        ground = torch.where(n_flat > 0, s["ground_pitch"] + (measured - s["ground_pitch"]) * (dt / GROUND_TAU),
                             s["ground_pitch"])
        double = (wa.all(-1, keepdim=True) & (mode != M.CYCLIC_WALKING)).float()
        # Initiation targets are ramped in over the first half of the weight shift (a step change
        # throws the robot), the second half lets the body settle over the stance foot.
        initiating = (mode == M.INITIATION).float() * (2 * mode_time / self.modes.shift_time).clamp(0, 1)
        balance_y, balance_x = R.standing_balance(double, initiating, feet_f, feet_l, xcom_f[:, None],
                                                  xcom_l[:, None], self.modes.stance_leg, an)
        # On a slope the ankle targets follow the ground by ankle.c_ground (1: fully, absent: flat).
        follow = ground * an["c_ground"] if an.get("c_ground") is not None else 0.0
        ankle_y = R.ankle_reflex(swing, st, pr, foot_pitch, foot_rate, leg_q[..., ANKLE_Y],
                                 leg_qd[..., ANKLE_Y], follow, an) + balance_y
        ankle_x = R.foot_roll(side_angle, side_rate, leg_q[..., ANKLE_X], leg_qd[..., ANKLE_X], an)

        # Control Forward Velocity at the ankles of legs on the ground, a new action every period.
        progress = (leg_clock / c["xcom"]["step_duration"]).clamp(0, 1) * (~swing)
        cfv_state = torch.stack([com_f[:, None] - feet_f, vel_f[:, None].expand(-1, 2), progress], -1)
        error = vel_f[:, None] - self.v_ref
        integral = torch.where(mode == M.CYCLIC_WALKING, (s["cfv_integral"] + error * dt).clamp(-1, 1),
                               s["cfv_integral"])
        cfv_clock = s["cfv_clock"] + dt
        cyclic_now = (mode == M.CYCLIC_WALKING).float()
        held = ("cfv_hold", "cfv_place", "cfv_clear", "cfv_hip")
        if self.cfv is None:
            cfv = {k: torch.zeros_like(s[k]) for k in held}
        else:
            due = cfv_clock >= self.cfv_period - 1e-6
            new = self._cfv_outputs(self.cfv(cfv_state, error, integral), lead, cyclic_now)
            cfv = {k: torch.where(due, v, s[k]) for k, v in zip(held, new)}
            cfv_clock = torch.where(due, torch.zeros_like(cfv_clock), cfv_clock)
        on_ground = (contact | stance | pr).float() * walking
        ground_share = on_ground / on_ground.sum(-1, keepdim=True).clamp_min(1)
        # CFV regulates the speed of cyclic walking. Walking initiation has its own push: ankle
        # dorsi-flexion moves the centre of pressure behind the CoM so that the body falls forward
        # into the first step (the tibialis anterior burst of human gait initiation).
        tau_cfv = cfv["cfv_hold"] * ground_share * cyclic_now
        tau_push = an["initiation_torque"] * ground_share * (mode == M.INITIATION).float()

        ankle_y = ankle_y + tau_lp + tau_cfv + tau_push
        legs = torch.stack([hips[..., 0] + balance_x, hips[..., 1], hips[..., 2], tau_knee, ankle_y, ankle_x], -1)

        # Hold control of the passive joints: abdomen and arms.
        ho = c["holds"]
        holds = R.hold_control(q[:, 12:] - q.new_tensor(ho["posture"]), qd[:, 12:], ho)
        action = torch.cat([legs.reshape(B, 12), holds], -1)

        # ΔXcom relative to the supporting foot (Xcom Correction); rewards and fitness read it.
        lead_progress = (lead * progress).sum(-1, keepdim=True)
        delta_xcom = R.xcom_correction(xcom_f[:, None] - foot_f, lead_progress, self.v_ref,
                                       c["xcom"]["step_duration"])

        new_state = {"mode": mode, "mode_time": mode_time, "phase": phase, "phase_time": phase_time,
                     "leg_clock": leg_clock, "cfv_integral": integral, "cfv_clock": cfv_clock, **cfv,
                     "ground_pitch": ground}
        ones = torch.ones_like(thigh)
        torques = {"leg_propel": tau_lp, "active_hip_swing": torch.where(ls, tau_ahs, 0 * tau_ahs),
                   "lock_hip": tau_lh, "cfv": tau_cfv, "posture": posture, "foot_placement": free,
                   "initiation_push": tau_push, "knee": tau_knee,
                   "ankle": torch.stack([ankle_y - tau_lp - tau_cfv - tau_push, ankle_x], -1),
                   "holds": holds}
        activity = {"leg_propel": pr.float(), "active_hip_swing": (ls & (tau_ahs != 0)).float(),
                    "lock_hip": hs.float(),
                    "cfv": (ground_share > 0).float() * cyclic_now * (self.cfv is not None),
                    "initiation_push": (tau_push != 0).float(),
                    "posture": weight, "foot_placement": swing.float(), "knee": ones, "ankle": ones,
                    "holds": ones[:, :1]}
        return {"action": action, "next": new_state, "delta_xcom": delta_xcom, "lock_hip_torque": tau_lh,
                "torque": {u: torques[u] for u in UNITS}, "activity": {u: activity[u] for u in UNITS}}
