# @package _global_
# emrl_rough9cm with the paper's update: one exploration per update on one terrain, raw returns,
# sigma = 20 of all episodes, 120 episodes.
#   python scripts/train.py experiment=emrl_rough9cm_paper
defaults:
  - emrl_rough9cm

run_dir: outputs/emrl_rough9cm_paper/seed${seed}
trainer:
  K: 1                          # one exploration per update (Algorithm 1)
  terrains: 1                   # one episode per exploration
  common_terrain: false         # raw returns of Eq. (11)/(14)
  memory_updates: null          # sigma among all episodes (Eq. (13))
  episodes: 120                 # episodes = updates
