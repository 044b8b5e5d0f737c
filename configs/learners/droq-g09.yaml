# DroQ that validates and keeps its best policy (droq-validated.yaml), with the discount 0.9 instead of 0.99.
# The observation (reading, target, pitch) does not hold the time left, so the level start state looks the same
# at every step: waiting there is valued at gamma * V, 1 % below acting at 0.99 — about what the entropy bonus
# pays for waiting (alpha 0.01 times the entropy of actions that the level clip makes all alike) — and the
# policy drifts into waiting and doses nothing. At 0.9 waiting costs 10 % of V. The reward is the progress
# of each step, so a short horizon loses little (0.9^10 = 0.35 still reaches the end of an episode).
algorithm: sac
critic_dropout: 0.01
critic_layer_norm: true
gradient_steps: 10
gamma: 0.9
demonstration_episodes: 10
learning_starts_episodes: 0
validate_every: 30
validation_episodes: 2
# Re-validation (issue 30): the 3 best validated policies are scored again at the end on 5 fresh episodes per
# powder, and the best of those is the run's policy; 8 validation episodes alone pick partly for luck. It only
# reads policies, so training is as before (issue 14's runs had it off: revalidate_best 0).
revalidate_best: 3
revalidation_episodes: 5
