"""GE-D3QN and its baselines: networks, replay, double-DQN learning, training, checkpoints.

The only package that imports torch.
"""
