# A small, CPU-friendly setting: trains GE-D3QN on the demo field in a few minutes on 2 cores.
# Every key is optional; the defaults are the paper's Table 1 (see docs/training.md).
episodes: 200
n_envs: 8
learning_rate: 0.001
gamma: 0.9
epsilon_initial: 1.0
epsilon_final: 0.02
epsilon_decay: 0.98       # per episode: ~0.05 after 150 episodes
batch_size: 64
batch_reuse: 4
minibatches_per_round: 1
learning_starts: 64
target_update_every: 25
checkpoint_every: 40
network:
  core: gru
  global_channels: [4, 8, 16]
  global_pool: [[1, 2, 2], [2, 2, 2], [2, 2, 2]]
  global_features: 64
  local_channels: [8, 16]
  local_features: 32
  hidden: 64
  fc: 64
