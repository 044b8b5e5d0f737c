# DroQ (droq.yaml) that keeps its best policy: every 30 episodes the deterministic policy is scored on 8
# held-out low-fidelity episodes (2 per powder, the same every time) and the best one is the run's policy
# (SB3's EvalCallback with best-model saving). Training is the same as droq.yaml's, episode for episode;
# the 11 validations of a 330-episode run cost about 88 episodes of simulation (not counted in the budget).
algorithm: sac
critic_dropout: 0.01
critic_layer_norm: true
gradient_steps: 10
demonstration_episodes: 10
learning_starts_episodes: 0
validate_every: 30
validation_episodes: 2
