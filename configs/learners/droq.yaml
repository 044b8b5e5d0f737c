# DroQ (Hiraoka et al. 2022): SAC whose critics have dropout and layer normalisation, which keeps them
# stable at many gradient steps per environment step (the paper's 20; 10 here: a simulated episode costs
# 3 s, ten updates about 1.7 s more).
algorithm: sac
critic_dropout: 0.01
critic_layer_norm: true
gradient_steps: 10
# Started from 10 episodes of the scripted baseline (see sac-demos.yaml): without them no learner doses.
demonstration_episodes: 10
learning_starts_episodes: 0
