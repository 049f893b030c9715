"""Train the CFV reflex with torchrl's A2CLoss on the reflex env: ordinary TorchRL code, no glue.

    .venv/bin/python examples/reflex_a2c.py --batches 50

The actor's mean is the CFV network of Eq. (10): after training, B4LC(config, cfv=CFVSlot(net))
walks with it (what scripts/evaluate.py checkpoint= runs for an EM-RL or PPO checkpoint).
"""
import argparse

import torch
from torch import nn
from torchrl.collectors import Collector
from torchrl.envs import RewardSum, TransformedEnv
from torchrl.modules import MLP, ValueOperator
from torchrl.objectives import A2CLoss
from torchrl.objectives.value import GAE

from b4lc_torch.envs import make_reflex_env
from b4lc_torch.modules import CFVNetwork, RBFBasis, make_cfv_actor

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--batches", type=int, default=50)
parser.add_argument("--envs", type=int, default=4, help="robots stepped side by side")
parser.add_argument("--decisions", type=int, default=128, help="CFV decisions per robot and batch")
parser.add_argument("--steps", type=int, default=30, help="walking steps that end an episode (>= 2)")
args = parser.parse_args()

torch.manual_seed(0)
env = TransformedEnv(make_reflex_env("rough", args.envs, seed=0, controller="hand_tuned", steps=args.steps),
                     RewardSum())
net = CFVNetwork(RBFBasis((2, 5, 2)), max_torque=env.max_torque)
actor = make_cfv_actor(net, sigma_init=5.0, sigma_min=1.0, sigma_max=15.0, spec=env.action_spec)
critic = ValueOperator(nn.Sequential(nn.Flatten(-2), MLP(in_features=6, out_features=1, num_cells=[64])),
                       in_keys=["cfv_state"])
loss = A2CLoss(actor, critic)
advantage = GAE(gamma=0.95, lmbda=0.95, value_network=critic)
optim = torch.optim.Adam(loss.parameters(), lr=0.01)
frames = args.envs * args.decisions
collector = Collector(env, actor, frames_per_batch=frames, total_frames=args.batches * frames,
                      auto_register_policy_transforms=False)
for i, data in enumerate(collector):
    advantage(data)  # not differentiable: no graph through the critic's targets
    out = loss(data.reshape(-1))
    (out["loss_objective"] + out["loss_critic"] + out["loss_entropy"]).backward()
    optim.step()
    optim.zero_grad()
    done, returns = data["next", "done"], data["next", "episode_reward"][data["next", "done"]]
    print(f"batch {i}: reward/decision {data['next', 'reward'].mean():.3f}, {int(done.sum())} episodes"
          + (f", mean return {returns.mean():.2f}" if done.any() else ""), flush=True)
collector.shutdown()
