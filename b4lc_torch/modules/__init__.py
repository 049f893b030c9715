"""Neural modules of B4LC (reflex networks) and the CFV reflex as a Gaussian TorchRL actor."""

from b4lc_torch.modules.actor import BoundedScale, make_cfv_actor
from b4lc_torch.modules.cfv import CFVNetwork, RBFBasis, make_cfv_module

__all__ = ["BoundedScale", "CFVNetwork", "RBFBasis", "make_cfv_actor", "make_cfv_module"]
