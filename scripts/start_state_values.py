"""The critic's view of the level start state: Q(s0, a) of a trained run over the pitch action, beside its
policy's action there (issue 14: why DroQ's policy at times doses nothing).

    .venv/bin/python scripts/start_state_values.py runs/learning/runs/droq/<design key>/seed-1 [more runs]

s0 is the observation every episode starts in (nothing dispensed, the task's target, level tool). A pitch
action ≤ 0 there leaves the tool level, so the next observation is s0 again: the observation does not hold
the time left, and the critic can only value waiting as γ·V(s0). Prints, per run, the policy's deterministic
action and Q (the smaller of the two critics) for pitch actions from −1 to 1 at a full shake.
"""

from __future__ import annotations

import argparse

import numpy as np

from powder_codesign.train import TrainingRun

PITCH_ACTIONS = (-1.0, -0.5, 0.0, 0.25, 0.5, 0.75, 1.0)


def start_state_values(run: TrainingRun) -> tuple[np.ndarray, list[float]]:
    """(the policy's deterministic action at s0, Q(s0, (pitch, 1)) for each of PITCH_ACTIONS)."""
    import torch

    model = run.load_model()
    model.policy.set_training_mode(False)
    target = run.task.target_mg[0] / run.task.target_scale  # type: ignore[index]
    obs = np.array([0.0, target, 0.0], dtype=np.float32)
    action = model.predict(obs, deterministic=True)[0]
    with torch.no_grad():
        states = torch.tensor(np.repeat(obs[None], len(PITCH_ACTIONS), axis=0))
        actions = torch.tensor([[a, 1.0] for a in PITCH_ACTIONS], dtype=torch.float32)
        values = torch.min(torch.cat(model.critic(states, actions), dim=1), dim=1).values
    return action, [float(v) for v in values]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", help="training run folders (<root>/<design key>/seed-<n>)")
    args = parser.parse_args()
    print("| run | γ | episodes | policy's pitch action at s0 | " +
          " | ".join(f"Q(s0, {a:+.2f})" for a in PITCH_ACTIONS) + " |")
    print("|---" * (4 + len(PITCH_ACTIONS)) + "|")
    for folder in args.runs:
        run = TrainingRun.from_folder(folder)
        action, values = start_state_values(run)
        print(f"| {folder} | {run.settings.gamma:g} | {run.episodes} | {action[0]:+.2f} | " +
              " | ".join(f"{v:.3f}" for v in values) + " |")


if __name__ == "__main__":
    main()
