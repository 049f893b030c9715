"""TorchRL environments of b4lc_torch: the batched biped (joint torques per 2 ms control step)
and the reflex env over it (ankle CFV torques per 25 ms CFV decision)."""
from b4lc_torch.envs.batched import OBS_DIMS, BipedEnv, make_env
from b4lc_torch.envs.reflex import ReflexEnv, make_reflex_env

__all__ = ["OBS_DIMS", "BipedEnv", "ReflexEnv", "make_env", "make_reflex_env"]
