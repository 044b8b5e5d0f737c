# TQC (Kuznetsov et al. 2020, sb3-contrib): distributional critics whose top quantiles are dropped from
# the target, against overestimation; four gradient steps per environment step (about 1 s per episode).
algorithm: tqc
n_quantiles: 25
top_quantiles_to_drop: 2
gradient_steps: 4
