"""The weighing task as a Gymnasium environment, ``PowderWeighing-v0`` (SPEC §3)."""

from powder_codesign.env.registration import ENV_ID, register_envs

__all__ = ["ENV_ID", "register_envs"]
