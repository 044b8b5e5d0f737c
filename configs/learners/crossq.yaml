# CrossQ (Bhatt et al. 2024, sb3-contrib): batch-normalised critics without target networks, sample
# efficient at one gradient step per environment step; its own learning rate 1e-3; 256-wide critics
# (sb3-contrib's default 1024 costs 115 ms an update here).
algorithm: crossq
learning_rate: 0.001
net_arch: [256, 256]
# Started from 10 episodes of the scripted baseline (see sac-demos.yaml): without them no learner doses.
demonstration_episodes: 10
learning_starts_episodes: 0
