"""Training settings as dataclasses: each field is the one statement of a setting's default and
type, its metadata the range a value must lie in and whether a resumed run may change it.

:func:`register_configs` stores them in Hydra's ``ConfigStore`` as the schemas of the
``trainer`` group (``base_pso``, ``base_emrl``, ``base_ppo``; ``configs/trainer/*.yaml`` name
them in their ``defaults``), so an unknown key or a value of the wrong type fails while the
config is composed. :func:`load_settings` builds the same dataclasses from any mapping (a
notebook needs no Hydra), with one-line :class:`ConfigError` messages naming the key.

The defaults are the paper's protocol (Sections V-A and V-B); each recipe behind a shipped
artefact is an overlay in ``configs/experiment/``.
"""
import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar, List, Optional

from omegaconf import MISSING, OmegaConf
from omegaconf.errors import OmegaConfBaseException

from b4lc_torch.control.motor_patterns import PARAM_NAMES
from b4lc_torch.control.presets import PRESET_SUFFIXES, preset_path
from b4lc_torch.optim.pso import PAPER_BOUNDS
from b4lc_torch.workers import BACKENDS, check_ray_address
from suites import terrain

__all__ = ["ConfigError", "Settings", "RunSettings", "PSOSettings", "PSOBounds", "RBFSettings",
           "CFVTaskSettings", "EMRLSettings", "PPOSettings", "SETTINGS", "load_settings",
           "mutable_keys", "register_configs", "setting"]

LOGGER_TYPES = ("auto", "tensorboard", "csv", "none")
#: ``trainer.return_per``: Eq. (11) summed over the 25 ms samples (time) or per walking step (step).
RETURN_PER = ("time", "step")


class ConfigError(ValueError):
    """A bad training setting; the message names the key (``trainer.n_particles: ...``)."""


def setting(default: Any = dataclasses.MISSING, *, factory: Any = dataclasses.MISSING,
            ge: float | None = None, gt: float | None = None, le: float | None = None,
            choices: tuple | None = None, mutable: bool = False) -> Any:
    """A settings field: its default (or ``factory``), the range of a number (``ge``, ``gt``,
    ``le``), the allowed strings (``choices``), and ``mutable`` (a resumed run may change it)."""
    meta = {"ge": ge, "gt": gt, "le": le, "choices": choices, "mutable": mutable}
    return field(default=default, default_factory=factory, metadata=meta)


def _fail(key: str, what: str, value: Any) -> None:
    raise ConfigError(f"{key}: {what}, got {value!r}")


class Settings:
    """Base of the settings dataclasses: checks each field against its metadata."""

    prefix: ClassVar[str] = "trainer"

    def key(self, name: str) -> str:
        return f"{self.prefix}.{name}" if self.prefix else name

    def require(self, ok: bool, name: str, what: str) -> None:
        """One-line :class:`ConfigError` ``<prefix>.<name>: <what>, got <value>`` unless ``ok``."""
        if not ok:
            _fail(self.key(name), what, getattr(self, name))

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            v, m = getattr(self, f.name), f.metadata
            if v is None or not m:
                continue
            if isinstance(v, float):
                self.require(math.isfinite(v), f.name, "must be a finite number")
            for bound, ok in (("ge", lambda b: v >= b), ("gt", lambda b: v > b), ("le", lambda b: v <= b)):
                if m.get(bound) is not None:
                    self.require(ok(m[bound]), f.name, f"must be {dict(ge='>=', gt='>', le='<=')[bound]} {m[bound]}")
            if m.get("choices") is not None:
                self.require(v in m["choices"], f.name, f"must be one of {list(m['choices'])}")


def mutable_keys(cls: type) -> set[str]:
    """The fields of ``cls`` that a resumed run may change."""
    return {f.name for f in dataclasses.fields(cls) if f.metadata.get("mutable")}


def check_preset(settings: Settings, name: str) -> None:
    """The field ``name`` names a preset (``b4lc_torch/presets/<name>.yaml``) or a YAML file."""
    value = getattr(settings, name)
    settings.require(bool(value), name, "must be a preset name or .yaml path")
    try:
        preset_path(value)
    except (ValueError, FileNotFoundError) as e:
        raise ConfigError(f"{settings.key(name)}: {e}") from None


# ------------------------------------------------------------------------------ run
@dataclass
class RaySettings(Settings):
    prefix: ClassVar[str] = "ray"
    address: Optional[str] = None      # null: a local Ray; auto: the cluster of this node; or <head ip>:6379

    def __post_init__(self) -> None:
        try:
            check_ray_address(self.address)
        except ValueError as e:
            raise ConfigError(str(e)) from None


@dataclass
class RunSettings(Settings):
    """The top-level (non-trainer) keys of a training config (``configs/train.yaml``)."""

    prefix: ClassVar[str] = ""
    run_dir: str = setting()           # the run folder: CSV logs, checkpoint.pt, figures (relative to the cwd)
    seed: int = setting(0, ge=0)       # PSO swarm / EM-RL exploration, env seeds per iteration
    resume: bool = setting(False, mutable=True)     # continue from <run_dir>/checkpoint.pt (bit-exact)
    overwrite: bool = setting(False, mutable=True)  # start over in a run_dir that holds a checkpoint
    # TorchRL logger mirror: auto (tensorboard if importable, else csv) | tensorboard | csv | none
    logger: str = setting("auto", choices=LOGGER_TYPES, mutable=True)
    progress: bool = setting(True, mutable=True)    # tqdm progress bar
    compile: bool = setting(False, mutable=True)    # torch.compile the controller (~20x faster steps, ~30 s)
    ray: RaySettings = setting(factory=RaySettings, mutable=True)  # trainer.backend=ray: where the actors run
    experiment: Optional[str] = setting(None, mutable=True)  # the configs/experiment overlay of the run

    def __post_init__(self) -> None:
        super().__post_init__()
        self.require(bool(self.run_dir), "run_dir", "must be a folder path")


@dataclass
class TrainConfig(RunSettings):
    """Schema of ``configs/train.yaml``: the run keys and a ``trainer`` group."""

    trainer: Any = MISSING


# ------------------------------------------------------------------------------ PSO
def _paper_bound(name: str) -> Any:
    i = PAPER_BOUNDS.names.index(name)
    return setting(factory=lambda: [PAPER_BOUNDS.lower[i], PAPER_BOUNDS.upper[i]])


@dataclass
class PSOBounds(Settings):
    """Search space of Eq. (4), ``[lower, upper]`` per motor-pattern parameter, within [0, 1]
    (T1, T2 are fractions of T3, A of max_torque)."""

    prefix: ClassVar[str] = "trainer.bounds"
    T_a1: List[float] = _paper_bound("T_a1")
    T_a2: List[float] = _paper_bound("T_a2")
    A_a: List[float] = _paper_bound("A_a")
    T_h1: List[float] = _paper_bound("T_h1")
    T_h2: List[float] = _paper_bound("T_h2")
    A_h: List[float] = _paper_bound("A_h")

    def __post_init__(self) -> None:
        for n in PARAM_NAMES:
            b = getattr(self, n)
            self.require(len(b) == 2 and all(math.isfinite(x) for x in b), n, "must be [lower, upper] numbers")
            if not b[0] < b[1]:
                raise ConfigError(f"{self.key(n)}: lower {b[0]} must be < upper {b[1]}")
            self.require(0.0 <= b[0] and b[1] <= 1.0, n, "must lie in [0, 1]")

    @property
    def lower(self) -> tuple[float, ...]:
        return tuple(float(getattr(self, n)[0]) for n in PARAM_NAMES)

    @property
    def upper(self) -> tuple[float, ...]:
        return tuple(float(getattr(self, n)[1]) for n in PARAM_NAMES)


@dataclass
class PSOSettings(Settings):
    """PSO of the six motor-pattern parameters (Sections III-B/C, V-A)."""

    name: str = setting("pso", choices=("pso",))
    n_particles: int = setting(20, ge=2)          # swarm size = robots of the batched env
    iterations: int = setting(200, ge=1, mutable=True)
    switch_iteration: int = setting(160, ge=0)    # omega of Eq. (2): w_global, then w_local from here on
    w_global: float = setting(0.9, ge=0.0)
    w_local: float = setting(0.4, ge=0.0)
    c1: float = setting(1.49445, ge=0.0)          # acceleration constants of Eq. (2)
    c2: float = setting(1.49445, ge=0.0)
    vmax_fraction: float = setting(0.5, gt=0.0)   # |v_d| <= vmax_fraction * (upper_d - lower_d)
    bound_handling: str = setting("reflect", choices=("reflect", "clamp"))
    # F = k1 f1 - k2 f2 - k3 f3 - k4 f4 (Eq. (5)): walking steps, sum |dXcom| per step, mean
    # (V_ref - V)^2 in cyclic walking, mean Lock Hip torque (N m); the paper gives no values.
    k1: float = setting(1.0, ge=0.0)
    k2: float = setting(1.0, ge=0.0)
    k3: float = setting(50.0, ge=0.0)             # the speed term outweighs the dXcom a slower gait saves
    k4: float = setting(0.02, ge=0.0)
    k5: float = setting(0.0, ge=0.0)              # beyond Eq. (5): - k5 |sagittal hip + ankle torque| per step
    k6: float = setting(0.0, ge=0.0)              # beyond Eq. (5): - k6 (V_ref - mean V)^2 in cyclic walking
    k7: float = setting(0.0, ge=0.0)              # beyond Eq. (5): - k7 walk_violation (gait outside WALK_BOUNDS)
    v_ref: float = setting(1.2, gt=0.0)           # m/s (Sec. VI-A)
    bounds: PSOBounds = setting(factory=PSOBounds)
    steps: int = setting(30, ge=1)                # walking steps that end an episode as a success
    episodes_per_particle: int = setting(1, ge=1)  # noise seeds averaged per particle (1: the paper's test)
    final_validation: int = setting(0, ge=0, mutable=True)  # V more runs of each personal best at the end
    time_limit: float = setting(20.0, gt=0.0)     # s, safety net for a robot that neither falls nor walks
    base_controller: str = setting("hand_tuned")  # preset name or .yaml path
    export_preset: Optional[str] = setting(None, mutable=True)  # also write the result here (.yaml)
    num_threads: Optional[int] = setting(None, ge=1, mutable=True)  # env threads (null: cores shared out)
    workers: int = setting(2, ge=1, mutable=True)  # processes the robots are split over (1: this one)
    backend: str = setting("local", choices=BACKENDS, mutable=True)  # local processes | Ray actors

    def __post_init__(self) -> None:
        super().__post_init__()
        check_preset(self, "base_controller")
        self.require(self.export_preset is None or self.export_preset.endswith(PRESET_SUFFIXES),
                     "export_preset", "must be null or a .yaml path")


# ------------------------------------------------------------------------------ CFV
@dataclass
class RBFSettings(Settings):
    """RBF grid of Eq. (10) over s = [x1 CoM-foot (m), x2 CoM velocity (m/s), x3 stance progress]."""

    prefix: ClassVar[str] = "trainer.rbf"
    centers_per_dim: List[int] = setting(factory=lambda: [2, 5, 2])  # 20 features, 5 along the speed
    low: List[float] = setting(factory=lambda: [-0.3, 0.0, 0.0])
    high: List[float] = setting(factory=lambda: [0.3, 2.0, 1.0])
    width_factor: float = setting(1.0, gt=0.0)

    def __post_init__(self) -> None:
        super().__post_init__()
        self.require(len(self.centers_per_dim) == 3 and min(self.centers_per_dim) >= 1, "centers_per_dim",
                     "must be 3 integers >= 1 (x1, x2, x3)")
        for name in ("low", "high"):
            self.require(len(getattr(self, name)) == 3, name, "must have 3 entries")
        for d, (lo, hi) in enumerate(zip(self.low, self.high)):
            if not lo < hi:
                raise ConfigError(f"{self.key('low')}: low[{d}]={lo} must be < high[{d}]={hi}")


@dataclass
class CFVTaskSettings(Settings):
    """What EM-RL and PPO of the CFV reflexes share: the network, reward (14), the training
    ground and episodes, the base controller, evaluation and plotting."""

    reward_gain: float = setting(3.0, gt=0.0)     # k of Eq. (14): r = exp(-k |dXcom|), 1/m
    rbf: RBFSettings = setting(factory=RBFSettings)
    output_scale: float = setting(1.0, gt=0.0)    # N m per unit of theta^T Phi
    max_torque: Optional[float] = setting(60.0, gt=0.0)  # N m clamp of the CFV torque (null: none)
    init_std: float = setting(2.0, ge=0.0)        # theta_0 ~ N(0, init_std^2) ("initialized randomly")
    max_height: float = setting(0.04, ge=0.0)     # m, structures of the training ground (4 cm, Sec. V-B)
    density: float = setting(terrain.DENSITY, gt=0.0)  # structures per m² of the training ground
    steps: int = setting(30, ge=1)                # walking steps that end an episode (or a fall)
    time_limit: float = setting(25.0, gt=0.0)     # s, safety net
    base_controller: str = setting("optimized")   # the PSO result (hand_tuned while it is missing)
    eval_every: int = setting(50, ge=0, mutable=True)  # evaluate the mean policy every N updates (0: never)
    eval_episodes: int = setting(16, ge=1, mutable=True)  # robots per evaluation, the same terrains each time
    plot_group: Optional[int] = setting(10, ge=1, mutable=True)  # episodes per point of the figure (null: per update)
    num_threads: Optional[int] = setting(None, ge=1, mutable=True)  # env threads (null: cores shared out)

    def __post_init__(self) -> None:
        super().__post_init__()
        check_preset(self, "base_controller")

    @property
    def output_scales(self) -> tuple[float, ...]:
        """Per CFV output: its unit per unit of theta^T Phi (the ankle alone: N m)."""
        return (self.output_scale,)

    @property
    def output_limits(self) -> tuple[float, ...] | None:
        """Per CFV output: its clamp (None: no clamp)."""
        return None if self.max_torque is None else (self.max_torque,)

    @property
    def n_outputs(self) -> int:
        return len(self.output_scales)


@dataclass
class EMRLSettings(CFVTaskSettings):
    """EM-RL of the learned CFV reflexes a = theta^T Phi(s) (Sections IV, V-B, Algorithm 1)."""

    name: str = setting("emrl", choices=("emrl",))
    episodes: int = setting(500, ge=1, mutable=True)  # explorations in all (updates = episodes / K; Sec. V-B: 500)
    K: int = setting(1, ge=1)                     # explorations per update, run side by side
    num_best: int = setting(10, ge=1)             # sigma of Eq. (13): the best episodes an update uses
    memory_updates: Optional[int] = setting(None, ge=1)  # sigma among the last N updates' episodes (null: all)
    explore_scale: float = setting(15.0, gt=0.0)  # std of theta_k = theta + eps (theta in N m)
    decay: float = setting(0.99, gt=0.0, le=1.0)  # exploration scale *= decay after every update
    min_scale: float = setting(2.0, gt=0.0)       # floor of the exploration scale
    return_per: str = setting("time", choices=RETURN_PER)  # time: Eq. (11); step: mean r times walking steps
    # rad per unit of a second output theta_p^T Phi added to the swing leg's foot-placement angle
    # (forward > 0), and its clamp with max_torque set; null: the paper's ankle-only CFV
    placement_scale: Optional[float] = setting(None, gt=0.0)
    max_placement: float = setting(0.2, gt=0.0)
    # rad per unit of a third output theta_c^T Phi (after the placement's) added to the swing knee's
    # flexion target knee.swing_angle (foot clearance), and its clamp with max_torque set; null: none
    clearance_scale: Optional[float] = setting(None, gt=0.0)
    max_clearance: float = setting(0.5, gt=0.0)
    terrains: int = setting(1, ge=1)              # terrains per exploration, returns averaged
    common_terrain: bool = setting(False)         # the K explorations share terrains, returns relative to their mean
    # Algorithm 1's stop: theta moved less than converge_tol (max-norm) in each of the last
    # converge_patience updates; null: never
    converge_tol: Optional[float] = setting(None, gt=0.0, mutable=True)
    converge_patience: int = setting(20, ge=1, mutable=True)
    workers: int = setting(1, ge=1, mutable=True)  # processes the robots are split over (1: this one)
    backend: str = setting("local", choices=BACKENDS, mutable=True)  # local processes | Ray actors

    def __post_init__(self) -> None:
        super().__post_init__()
        self.require(self.episodes % self.K == 0, "episodes", f"must be a multiple of trainer.K={self.K}")
        if self.clearance_scale is not None and self.placement_scale is None:
            raise ConfigError("trainer.clearance_scale: needs trainer.placement_scale (the third output "
                              "comes after it)")

    @property
    def output_scales(self) -> tuple[float, ...]:
        """The ankle (the paper's CFV), then swing foot placement, then swing knee flexion."""
        n = 1 + sum(v is not None for v in (self.placement_scale, self.clearance_scale))
        return (self.output_scale, self.placement_scale, self.clearance_scale)[:n]

    @property
    def output_limits(self) -> tuple[float, ...] | None:
        if self.max_torque is None:
            return None
        return (self.max_torque, self.max_placement, self.max_clearance)[:self.n_outputs]

    @property
    def updates(self) -> int:
        return self.episodes // self.K


@dataclass
class PPOSettings(CFVTaskSettings):
    """PPO of the CFV reflexes with stock TorchRL parts (Collector, GAE, ClipPPOLoss)."""

    name: str = setting("ppo", choices=("ppo",))
    frames: int = setting(51200, ge=1, mutable=True)  # CFV decisions (25 ms env steps) in all
    frames_per_batch: int = setting(1024, ge=1)   # decisions per collected batch
    num_envs: int = setting(8, ge=1)              # robots of the reflex env
    epochs: int = setting(4, ge=1)                # passes over each batch
    minibatch: int = setting(256, ge=1)           # decisions per gradient step
    actor_lr: float = setting(0.05, gt=0.0)       # Adam step of theta (N m) and of sigma's parameter
    critic_lr: float = setting(0.001, gt=0.0)
    gamma: float = setting(0.95, gt=0.0, le=1.0)  # discount per decision (~20 decisions: one walking step)
    lmbda: float = setting(0.95, ge=0.0, le=1.0)  # GAE lambda
    clip_epsilon: float = setting(0.2, gt=0.0)
    entropy_coeff: float = setting(0.0, ge=0.0)   # sigma is bounded by sigma_min / sigma_max instead
    critic_coeff: float = setting(1.0, ge=0.0)
    max_grad_norm: float = setting(1.0, gt=0.0)
    sigma_init: float = setting(5.0, gt=0.0)      # N m, exploration std of each ankle torque at the start
    sigma_min: float = setting(1.0, gt=0.0)       # N m, bounds of the learned sigma
    sigma_max: float = setting(15.0, gt=0.0)
    critic_cells: List[int] = setting(factory=lambda: [64, 64])  # hidden layers of the critic MLP
    max_height: float = setting(0.06, ge=0.0)
    eval_every: int = setting(5, ge=0, mutable=True)
    eval_episodes: int = setting(8, ge=1, mutable=True)
    plot_group: Optional[int] = setting(None, ge=1, mutable=True)

    def __post_init__(self) -> None:
        super().__post_init__()
        self.require(self.max_torque is not None, "max_torque", "must be a number (the env's action bound)")
        self.require(self.frames_per_batch % self.num_envs == 0, "frames_per_batch",
                     f"must be a multiple of trainer.num_envs={self.num_envs}")
        self.require(min(self.critic_cells, default=1) >= 1, "critic_cells", "must be layer widths >= 1")
        self.require(self.sigma_min <= self.sigma_init <= self.sigma_max, "sigma_init",
                     "must lie in [sigma_min, sigma_max]")

    @property
    def batches(self) -> int:
        return -(-self.frames // self.frames_per_batch)


#: The settings class of each trainer name.
SETTINGS = {"pso": PSOSettings, "emrl": EMRLSettings, "ppo": PPOSettings}


def load_settings(cls: type, section: Any, prefix: str = "trainer") -> Any:
    """``cls`` built from the mapping ``section`` over its defaults; unknown keys, values of the
    wrong type and out-of-range values raise a one-line :class:`ConfigError` naming the key."""
    try:
        merged = OmegaConf.merge(OmegaConf.structured(cls), section)
        return OmegaConf.to_object(merged)
    except OmegaConfBaseException as e:
        key = ".".join(k for k in (prefix, str(e.full_key or "")) if k)
        raise ConfigError(f"{key}: {str(e.msg).splitlines()[0]}") from None


def as_dict(settings: Any) -> dict:
    """Plain values of a settings dataclass (lists for its lists), as a checkpoint stores them."""
    return dataclasses.asdict(settings)


def register_configs() -> None:
    """Store the schemas in Hydra's ConfigStore: ``train_schema`` (``configs/train.yaml``) and the
    ``trainer`` group's ``base_<name>``."""
    from hydra.core.config_store import ConfigStore

    cs = ConfigStore.instance()
    cs.store(name="train_schema", node=TrainConfig)
    for name, cls in SETTINGS.items():
        cs.store(group="trainer", name=f"base_{name}", node=cls)

