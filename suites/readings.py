"""Named readings of the biped state, vectorised over any leading batch shape (numpy, no torch).

The dm_control ``Physics`` of :mod:`suites.biped` calls these with a batch of one; the batched
TorchRL env calls them on stacked ``qpos`` / ``qvel`` / ``sensordata`` of N simulations, so the
single-robot and batched views of the robot share one definition.

Frames: world frame, x = walking direction, y = left, z = up (paper Section V).
"""
from __future__ import annotations

import dataclasses

import mujoco
import numpy as np

GRAVITY = 9.81
# Pendulum length of the extrapolated centre of mass (Hof): the hip height of the model.
LEG_LENGTH = 0.954
OMEGA0 = float(np.sqrt(GRAVITY / LEG_LENGTH))

LEG_JOINTS = ("hip_x", "hip_z", "hip_y", "knee", "ankle_y", "ankle_x")
LEGS = ("left", "right")
JOINTS = (
    tuple(f"{j}_{leg}" for leg in LEGS for j in LEG_JOINTS)
    + ("abdomen_z", "abdomen_y", "abdomen_x")
    + tuple(f"{j}_{side}" for side in LEGS for j in ("shoulder_y", "shoulder_x", "elbow"))
)


@dataclasses.dataclass(frozen=True)
class SensorLayout:
    """Slices of ``sensordata`` for the named sensors of ``biped.xml``."""

    slices: dict[str, slice]

    @classmethod
    def from_model(cls, model: mujoco.MjModel) -> "SensorLayout":
        slices = {}
        for i in range(model.nsensor):
            adr, dim = int(model.sensor_adr[i]), int(model.sensor_dim[i])
            slices[model.sensor(i).name] = slice(adr, adr + dim)
        return cls(slices)

    def __call__(self, sensordata: np.ndarray, *names: str) -> np.ndarray:
        """The named sensors side by side along the last axis (a copy: never a view of live data)."""
        return np.concatenate([sensordata[..., self.slices[n]] for n in names], axis=-1)


def quat_to_rpy(quat: np.ndarray) -> np.ndarray:
    """Roll, pitch, yaw (rad, ZYX convention) of unit quaternions ``[..., 4]`` (w, x, y, z).

    Pitch > 0 is a forward lean (rotation about +y), roll > 0 a lean to the right (about +x).
    """
    w, x, y, z = np.moveaxis(quat, -1, 0)
    roll = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2 * (w * y - z * x), -1.0, 1.0))
    yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return np.stack([roll, pitch, yaw], axis=-1)


def xcom(com: np.ndarray, com_vel: np.ndarray, omega0: float = OMEGA0) -> np.ndarray:
    """Extrapolated centre of mass XcoM = x + v / ω0, ω0 = sqrt(g / l) (Hof 2005)."""
    return com + com_vel / omega0


def observe(qpos: np.ndarray, qvel: np.ndarray, sensordata: np.ndarray,
            layout: SensorLayout) -> dict[str, np.ndarray]:
    """All observations of the biped, each ``[..., dim]``; the keys of the env's observation spec.

    Every value is a fresh array, never a view of the arguments: the suite passes MuJoCo's live
    ``qpos`` / ``qvel``, and dm_control requires that consecutive observations share no memory.

    * ``joint_pos`` / ``joint_vel`` [21]: the actuated joints in actuator order (``JOINTS``).
    * ``pelvis_pos`` [3], ``pelvis_rpy`` [3], ``pelvis_vel`` [3] (world), ``pelvis_angvel`` [3] (world).
    * ``torso_rpy`` [3], ``torso_angvel`` [3]: the upper body above the abdomen joints.
    * ``com`` [3], ``com_vel`` [3], ``xcom`` [3]: whole-body centre of mass, its velocity, XcoM.
    * ``foot_pos`` [6], ``foot_vel`` [6]: sole centre of the left then right foot.
    * ``foot_force`` [4]: normal contact force (N) under heel and toe, left then right.
    """
    com = layout(sensordata, "com")
    com_vel = layout(sensordata, "com_vel")
    # One conversion for both orientations (pelvis from qpos, torso from its sensor).
    rpy = quat_to_rpy(np.stack([qpos[..., 3:7], layout(sensordata, "torso_quat")], axis=-2))
    return {
        "joint_pos": qpos[..., 7:].copy(),
        "joint_vel": qvel[..., 6:].copy(),
        "pelvis_pos": qpos[..., 0:3].copy(),
        "pelvis_rpy": rpy[..., 0, :],
        "pelvis_vel": qvel[..., 0:3].copy(),
        "pelvis_angvel": layout(sensordata, "pelvis_angvel"),
        "torso_rpy": rpy[..., 1, :],
        "torso_angvel": layout(sensordata, "torso_angvel"),
        "com": com,
        "com_vel": com_vel,
        "xcom": xcom(com, com_vel),
        "foot_pos": layout(sensordata, "sole_left", "sole_right"),
        "foot_vel": layout(sensordata, "sole_vel_left", "sole_vel_right"),
        "foot_force": layout(sensordata, "heel_left", "toe_left", "heel_right", "toe_right"),
    }


def fallen(pelvis_pos: np.ndarray, pelvis_rpy: np.ndarray, *, max_pitch: float,
           max_roll: float, min_height: float, ground: np.ndarray | float = 0.0) -> np.ndarray:
    """Fall test of Section V-A: pelvis pitch or roll beyond a threshold, or the pelvis too low.

    ``min_height`` is the pelvis height above ``ground``, the ground height under the pelvis
    (a slope's, see ``suites.biped.Biped.ground_height``); rough-ground structures are a few cm
    at most and count as height 0.
    """
    return ((np.abs(pelvis_rpy[..., 1]) > max_pitch) | (np.abs(pelvis_rpy[..., 0]) > max_roll)
            | (pelvis_pos[..., 2] - ground < min_height))


class StepCounter:
    """Counts walking steps as heel strikes, over a batch of robots.

    A heel strike of a leg is a touchdown (heel + toe force rising above ``contact_force``) after
    at least ``min_flight`` seconds in the air, with that foot landing ahead of the other foot.
    """

    def __init__(self, batch: int, contact_force: float = 50.0, min_flight: float = 0.08):
        self.contact_force = contact_force
        self.min_flight = min_flight
        self.steps = np.zeros(batch, dtype=np.int64)
        self._airborne_since = np.full((batch, 2), np.nan)

    def reset(self, mask: np.ndarray | None = None) -> None:
        mask = slice(None) if mask is None else mask
        self.steps[mask] = 0
        self._airborne_since[mask] = np.nan

    def update(self, time: np.ndarray, foot_force: np.ndarray, foot_pos: np.ndarray) -> np.ndarray:
        """Advance with the readings at ``time`` [B]; returns the heel-strike flags [B, 2]."""
        force = foot_force.reshape(*foot_force.shape[:-1], 2, 2).sum(-1)
        contact = force > self.contact_force
        lifted = ~contact & np.isnan(self._airborne_since)
        self._airborne_since[lifted] = np.broadcast_to(time[:, None], lifted.shape)[lifted]
        flight = time[:, None] - self._airborne_since  # nan while in contact
        x = foot_pos.reshape(*foot_pos.shape[:-1], 2, 3)[..., 0]
        ahead = x > x[:, ::-1]
        strike = contact & (flight >= self.min_flight) & ahead
        self._airborne_since[contact] = np.nan
        self.steps += strike.sum(-1)
        return strike


class StallDetector:
    """A robot that stops walking, over a batch: the pelvis advanced less than ``distance`` m
    (world x) during a whole ``window`` s (checked once per window from the episode start).

    Standing still scores well on ΔXcom-based returns (Eq. (14)) yet never reaches the step
    limit, so the tasks end such an episode like a fall.
    """

    def __init__(self, batch: int, window: float, distance: float):
        self.window, self.distance = window, distance
        self._x0 = np.full(batch, np.nan)
        self._t0 = np.zeros(batch)

    def reset(self, mask: np.ndarray | None = None) -> None:
        mask = slice(None) if mask is None else mask
        self._x0[mask] = np.nan

    def update(self, time: np.ndarray, x: np.ndarray) -> np.ndarray:
        """Advance with the pelvis x at ``time`` [B]; returns the stalled flags [B]."""
        start = np.isnan(self._x0)
        self._x0[start], self._t0[start] = x[start], time[start]
        due = time - self._t0 >= self.window - 1e-9
        stalled = due & (x - self._x0 < self.distance)
        self._x0[due], self._t0[due] = x[due], time[due]
        return stalled
