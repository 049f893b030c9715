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

#: The six joints of a leg, in the order of each leg's columns of ``JOINTS``.
LEG_JOINTS = ("hip_x", "hip_z", "hip_y", "knee", "ankle_y", "ankle_x")
#: Column of each of them within a leg's six (``joint_pos[..., :12].view(..., 2, 6)``).
HIP_X, HIP_Z, HIP_Y, KNEE, ANKLE_Y, ANKLE_X = range(len(LEG_JOINTS))
LEGS = ("left", "right")
JOINTS = (
    tuple(f"{j}_{leg}" for leg in LEGS for j in LEG_JOINTS)
    + ("abdomen_z", "abdomen_y", "abdomen_x")
    + tuple(f"{j}_{side}" for side in LEGS for j in ("shoulder_y", "shoulder_x", "elbow"))
)


def leg_columns(joint: int) -> tuple[int, ...]:
    """Columns of ``JOINTS`` (``joint_pos``, ``joint_vel``, ``action``) of the leg joint ``joint``
    (``HIP_X`` ... ``ANKLE_X``) of the left and the right leg."""
    return tuple(JOINTS.index(f"{LEG_JOINTS[joint]}_{leg}") for leg in LEGS)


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
    w, x, y, z = quat[..., 0], quat[..., 1], quat[..., 2], quat[..., 3]
    roll = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2 * (w * y - z * x), -1.0, 1.0))
    yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return np.stack([roll, pitch, yaw], axis=-1)


def xcom(com: np.ndarray, com_vel: np.ndarray, omega0: float = OMEGA0) -> np.ndarray:
    """Extrapolated centre of mass XcoM = x + v / ω0, ω0 = sqrt(g / l) (Hof 2005)."""
    return com + com_vel / omega0


#: The readings of :func:`observe`, in order, and their widths.
READINGS = {
    "joint_pos": 21, "joint_vel": 21, "pelvis_pos": 3, "pelvis_rpy": 3, "pelvis_vel": 3,
    "pelvis_angvel": 3, "torso_rpy": 3, "torso_angvel": 3, "com": 3, "com_vel": 3, "xcom": 3,
    "foot_pos": 6, "foot_vel": 6, "foot_force": 4, "foot_grf": 6,
}
# Where each copied reading comes from: ("qpos" | "qvel", first index) or the sensors it joins.
_SOURCES = {
    "joint_pos": ("qpos", 7), "joint_vel": ("qvel", 6), "pelvis_pos": ("qpos", 0),
    "pelvis_vel": ("qvel", 0), "pelvis_angvel": ("pelvis_angvel",), "torso_angvel": ("torso_angvel",),
    "com": ("com",), "com_vel": ("com_vel",), "foot_pos": ("sole_left", "sole_right"),
    "foot_vel": ("sole_vel_left", "sole_vel_right"),
    "foot_force": ("heel_left", "toe_left", "heel_right", "toe_right"),
    "foot_grf": ("grf_left", "grf_right"),  # the force of each foot on the ground: negated in gather
}


class PackedReadings:
    """Every reading of :func:`observe` side by side in one row per robot (the order of
    :data:`READINGS`), gathered from one *source* row per robot that holds ``qpos``, ``qvel`` and
    ``sensordata`` at the columns ``qpos_at``, ``qvel_at``, ``sensor_at``.

    :meth:`gather` is one ``np.take`` of every copied reading, the ``extra`` source columns
    (name -> column, e.g. the time of a MuJoCo state row, placed after the readings) and the two
    orientation quaternions (placed last, ``spare`` columns), then the roll-pitch-yaw and the
    XcoM computed in place. ``slices[name]`` is a reading's (or extra's) place in that row.
    """

    def __init__(self, layout: SensorLayout, qpos_at: int, qvel_at: int, sensor_at: int,
                 extra: dict[str, int] | None = None):
        base = {"qpos": qpos_at, "qvel": qvel_at}
        columns, self.slices = [], {}
        for name, dim in READINGS.items():
            src = _SOURCES.get(name)
            if src is None:  # computed below; any column will do
                cols = [qpos_at] * dim
            elif src[0] in base:
                cols = list(range(base[src[0]] + src[1], base[src[0]] + src[1] + dim))
            else:
                cols = [sensor_at + c for n in src for c in range(layout.slices[n].start, layout.slices[n].stop)]
            assert len(cols) == dim, name
            self.slices[name] = slice(len(columns), len(columns) + dim)
            columns += cols
        for name, col in (extra or {}).items():
            self.slices[name] = slice(len(columns), len(columns) + 1)
            columns.append(col)
        self.width = len(columns)
        torso = layout.slices["torso_quat"]
        columns += list(range(qpos_at + 3, qpos_at + 7)) + list(range(sensor_at + torso.start, sensor_at + torso.stop))
        self.index = np.asarray(columns, dtype=np.intp)
        self.spare = self.index.size - self.width

    def gather(self, source: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """``[..., width + spare]`` float64: the readings (and extras) of the ``[..., ncolumns]``
        source rows, then the spare columns (scratch: the quaternions)."""
        out = np.take(source, self.index, axis=-1, out=out, mode="clip")  # clip: no buffering
        s = self.slices
        # One conversion for both orientations (pelvis from qpos, torso from its sensor).
        rpy = quat_to_rpy(out[..., self.width:].reshape(*out.shape[:-1], 2, 4))
        out[..., s["pelvis_rpy"]] = rpy[..., 0, :]
        out[..., s["torso_rpy"]] = rpy[..., 1, :]
        out[..., s["xcom"]] = xcom(out[..., s["com"]], out[..., s["com_vel"]])
        np.negative(out[..., s["foot_grf"]], out=out[..., s["foot_grf"]])
        return out

    def split(self, row: np.ndarray) -> dict[str, np.ndarray]:
        """The readings of gathered rows by name (views of ``row``)."""
        return {name: row[..., self.slices[name]] for name in READINGS}


def observe(qpos: np.ndarray, qvel: np.ndarray, sensordata: np.ndarray,
            layout: SensorLayout, packed: PackedReadings | None = None) -> dict[str, np.ndarray]:
    """All observations of the biped, each ``[..., dim]``; the keys of the env's observation spec.

    Every value is a view of one fresh array, never of the arguments: the suite passes MuJoCo's
    live ``qpos`` / ``qvel``, and dm_control requires that consecutive observations share no
    memory. ``packed``: the :class:`PackedReadings` of a ``[qpos | qvel | sensordata]`` row
    (built here if not given).

    * ``joint_pos`` / ``joint_vel`` [21]: the actuated joints in actuator order (``JOINTS``).
    * ``pelvis_pos`` [3], ``pelvis_rpy`` [3], ``pelvis_vel`` [3] (world), ``pelvis_angvel`` [3] (world).
    * ``torso_rpy`` [3], ``torso_angvel`` [3]: the upper body above the abdomen joints.
    * ``com`` [3], ``com_vel`` [3], ``xcom`` [3]: whole-body centre of mass, its velocity, XcoM.
    * ``foot_pos`` [6], ``foot_vel`` [6]: sole centre of the left then right foot.
    * ``foot_force`` [4]: normal contact force (N) under heel and toe, left then right: the sum
      over the contacts in each touch site, the foot-contact signal of the controller. Not a
      ground reaction force: on rough ground the contacts on a structure's walls push from
      opposite sides, and their normal forces add up where they cancel in the net force.
    * ``foot_grf`` [6]: the ground reaction force (N, world frame) on the left then right foot,
      the net force of all its contacts (what a force plate reads).
    """
    nq, nv = qpos.shape[-1], qvel.shape[-1]
    packed = PackedReadings(layout, 0, nq, nq + nv) if packed is None else packed
    return packed.split(packed.gather(np.concatenate([qpos, qvel, sensordata], axis=-1)))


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
        np.copyto(self._airborne_since, time[:, None], where=lifted)
        flight = time[:, None] - self._airborne_since  # nan while in contact
        x = foot_pos.reshape(*foot_pos.shape[:-1], 2, 3)[..., 0]
        ahead = x > x[:, ::-1]
        strike = contact & (flight >= self.min_flight) & ahead
        np.copyto(self._airborne_since, np.nan, where=contact)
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
