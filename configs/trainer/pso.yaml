# PSO of the six motor-pattern parameters [T_a1, T_a2, A_a, T_h1, T_h2, A_h] (paper Sec. III-B/C, V-A).
# Every setting, its default (the paper's protocol) and its meaning: PSOSettings in
# b4lc_torch/trainers/settings.py; a key set here overrides it.
defaults:
  - base_pso
  - _self_
