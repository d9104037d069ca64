# The best setting found for 2 CPU cores (issue #12; ablations in docs/training.md): the demo's
# widths, Algorithm 1's schedule at 16 gradient steps per round of 8 episodes, masked actions,
# 3-step targets, bfloat16 updates, an ε = 0 evaluation every round with the best policy kept
# as best.pt (what `auvplan plan --checkpoint RUN_DIR` uses). Stops at `max_minutes` of training.
# The global encoder's layers are strided convolutions instead of Figure 6's convolution + max-pool
# (issue #25: ~2.6× less work per update on a CPU, learning on the suite unchanged; paper.yaml keeps the pooling).
episodes: 3000
n_envs: 8
learning_rate: 0.0005
gamma: 0.9
epsilon_initial: 1.0
epsilon_final: 0.02
epsilon_decay: 0.99       # per episode: 0.07 after 300 episodes
batch_size: 64
batch_reuse: 2
update_every: 20          # 160 environment steps per round: 8 minibatches × 2 = 16 gradient steps
learning_starts: 64
target_update_every: 50
checkpoint_every: 200
action_mask: true
n_step: 3
reward_scale: 0.1        # Q-values ~10× smaller: TD errors in the Huber loss's quadratic range
eval_every: 8
precision: auto           # bfloat16 where the CPU has AVX-512-BF16 / AMX (issue #12's machine did), else float32 (issue #25's AMD EPYC: AVX2 only)
max_minutes: 18
threads: null             # torch threads: null chooses them from the free cores (1 on 2 cores); a number fixes them, and with them the run (docs/training.md, "Threads")
network:
  core: gru
  global_downsample: stride
  global_channels: [4, 8, 16]
  global_pool: [[1, 2, 2], [2, 2, 2], [2, 2, 2]]
  global_features: 64
  local_channels: [8, 16]
  local_features: 32
  hidden: 64
  fc: 64
