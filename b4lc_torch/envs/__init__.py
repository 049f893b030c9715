"""TorchRL environments of b4lc_torch."""
from b4lc_torch.envs.batched import OBS_DIMS, BipedEnv, make_env

__all__ = ["OBS_DIMS", "BipedEnv", "make_env"]
