# TQC (Kuznetsov et al. 2020, sb3-contrib): distributional critics whose top quantiles are dropped from
# the target, against overestimation; four gradient steps per environment step (about 1 s per episode).
algorithm: tqc
n_quantiles: 25
top_quantiles_to_drop: 2
gradient_steps: 4
# Started from 10 episodes of the scripted baseline (see sac-demos.yaml): without them no learner doses.
demonstration_episodes: 10
learning_starts_episodes: 0
