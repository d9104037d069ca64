# The paper's Table 1 with our choice of network widths (the paper gives kernels, pooling and
# the 256-unit GRU, not channel counts). Hours on a CPU; minutes to an hour on a GPU.
episodes: 5000
n_envs: 8
learning_rate: 0.0001
gamma: 0.9
epsilon_initial: 1.0
epsilon_final: 0.0001
epsilon_decay: 0.995      # per episode: 0.05 after ~600 episodes, 0.01 after ~900
epsilon_per: episode
batch_size: 64
batch_reuse: 4
update_every: 4           # Algorithm 1's f_c: a minibatch per 4 environment steps, used 4 times:
                          # 20 gradient steps per 20-move episode, 10^5 in 5000 episodes
replay_capacity: 1000000
learning_starts: 256
target_update_every: 100
loss: huber
grad_clip: 10.0
checkpoint_every: 100
network:
  core: gru
  global_channels: [8, 16, 32]
  global_pool: [[1, 2, 2], [2, 2, 2], [2, 2, 2]]
  global_features: 256
  local_channels: [16, 32]
  local_features: 64
  hidden: 256
  fc: 128
