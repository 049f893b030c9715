# EM-RL of the learned CFV reflexes a = theta^T Phi(s) (paper Sec. IV, V-B, Algorithm 1).
# Every setting, its default (the paper's protocol: one exploration per update, sigma of all episodes,
# the ankle-only CFV, the return of Eq. (11), 4 cm ground) and its meaning: EMRLSettings in
# b4lc_torch/trainers/settings.py; a key set here overrides it. Recipes beyond it: configs/experiment/.
defaults:
  - base_emrl
  - _self_
