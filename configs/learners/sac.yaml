# SAC with the paper's settings: Stable-Baselines3's defaults (256 x 256 networks, Adam 3e-4, batch 256,
# one gradient step per environment step) with the fixed entropy coefficient 0.01 (docs/train.md).
# powder-codesign train --config configs/learners/sac.yaml
algorithm: sac
