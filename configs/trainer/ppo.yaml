# PPO of the learned CFV reflexes a ~ N(theta^T Phi(s), sigma^2) with stock TorchRL parts
# (Collector over the reflex env, GAE, ClipPPOLoss), beside EM-RL on the same problem.
# Every setting, its default and its meaning: PPOSettings in b4lc_torch/trainers/settings.py;
# a key set here overrides it.
defaults:
  - base_ppo
  - _self_
