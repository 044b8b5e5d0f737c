# SAC with the paper's settings (sac.yaml), its replay buffer first filled by 10 episodes of the scripted
# baseline (noise 0.2 on its actions): on the twin random actions never tilt the spoon far enough to pour,
# so plain SAC sees no reward (docs/train.md). Learning starts at once, from those episodes.
algorithm: sac
demonstration_episodes: 10
learning_starts_episodes: 0
