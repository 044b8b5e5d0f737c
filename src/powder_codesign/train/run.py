"""A training run: an off-policy learner (SAC by default) on one design and seed, checkpointed atomically,
resumable to a larger budget and warm-startable from another design's policy (SPEC §4).

Folder layout (``<root>/<design key>/seed-<seed>/``): ``checkpoint.json`` (the manifest: hashes, the run's
state and which folder of ``checkpoints/`` holds the checkpoint; switched in one rename), and in that folder
``model.zip`` (networks and optimisers, read weights-only), ``replay_buffer.npz``, ``rng.json`` (every random
stream, see :mod:`powder_codesign.train.resume`) and ``curve.csv`` (final error of every episode), and with
``validate_every`` ``validation.csv`` and ``best_policy.pt`` (:mod:`powder_codesign.train.validation`); ``tb/``
(TensorBoard); ``run.lock``, held while a process trains the run (a second one is refused). A run killed
at any moment and resumed has the same episodes as one never killed.
Checkpoints written before this layout (``model.zip`` and ``replay_buffer.pkl`` beside the manifest) still
resume, through SB3's unpickling loader.
"""

from __future__ import annotations

import csv
import dataclasses
import functools
import io
import json
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from powder_codesign.env import ENV_ID
from powder_codesign.env.task import TaskConfig
from powder_codesign.errors import InputError
from powder_codesign.morphology import ToolDesign
from powder_codesign.sim.config import Fidelity
from powder_codesign.train import checkpoint, resume
from powder_codesign.train.checkpoint import CheckpointError
from powder_codesign.train.settings import LearnerSettings
from powder_codesign.train.validation import Validation
from powder_codesign.utils import checks
from powder_codesign.utils.lock import run_folder
from powder_codesign.utils.log import stderr_log

#: Episodes between checkpoints unless told (rounded up to a multiple of the environments stepped together).
DEFAULT_CHECKPOINT_EVERY = 5


@dataclass
class _Progress:
    """Per-episode bookkeeping shared with the SB3 callback."""

    episodes: int
    budget: int
    errors: list[tuple[int, str, float]] = field(default_factory=list)
    validation: Validation = field(default_factory=Validation)
    started: float = field(default_factory=time.monotonic)
    #: episodes the run had when this session of training started (for the rate)
    resumed_at: int = -1

    def __post_init__(self) -> None:
        if self.resumed_at < 0:
            self.resumed_at = self.episodes

    def recent_error(self) -> float:
        """The mean final error (mg) of the last 20 episodes."""
        return float(np.mean([e for _, _, e in self.errors[-20:]]))


def _callback(progress: _Progress, label: str, show: bool, on_episode: Callable[[int, float], None] | None = None,
              threads: int = 1):
    import torch
    from stable_baselines3.common.callbacks import BaseCallback

    class EpisodeLogger(BaseCallback):
        """Records each episode's final error (learning curve, TensorBoard) and prints progress."""

        def _on_training_start(self) -> None:
            # after SB3 reset the environments: native code they start (an OpenMP runtime PyTorch shares) may
            # have set PyTorch to all cores, and trainings side by side then oversubscribe the machine
            torch.set_num_threads(threads)

        def _on_step(self) -> bool:
            for done, info in zip(self.locals["dones"], self.locals["infos"]):
                if not done:
                    continue
                progress.episodes += 1
                error = float(info["error_mg"])
                progress.errors.append((progress.episodes, info["material"], error))
                self.logger.record("weighing/error_mg", error)
                self.logger.record("weighing/episodes", progress.episodes)
                recent = progress.recent_error()
                if on_episode is not None:
                    on_episode(progress.episodes, recent)
                if show and (progress.episodes % 10 == 0 or progress.episodes == progress.budget):
                    rate = (progress.episodes - progress.resumed_at) / max(time.monotonic() - progress.started, 1e-9)
                    stderr_log(f"[{label}] episode {progress.episodes}/{progress.budget}  error (last 20) "
                               f"{recent:.2f} mg  {rate:.2f} episodes/s")
            return True

    return EpisodeLogger()


class TrainingRun:
    """An off-policy learner (:class:`LearnerSettings`: SAC, TQC, CrossQ or DroQ) for one (design, seed).

    :param root: folder of all runs; this run lives in ``root/<design key>/seed-<seed>``.
    :param design: the tool.
    :param seed: seed of the networks, the environment and the exploration.
    :param fidelity: environment fidelity used for training (a :class:`Fidelity` or its name).
    :param task: the weighing task (default: :class:`TaskConfig`'s defaults); an episode is its ``steps``.
    :param settings: the algorithm and its hyperparameters.
    :param checkpoint_every: episodes between checkpoints, a multiple of ``settings.n_envs`` (default: 5 rounded
        up to one).
    :param env_kwargs: more ``gymnasium.make`` arguments (``threads``); for older callers also, instead of
        *task*, its fields (``materials``, ``target_mg``, ``fill``, ``load_mg``).
    """

    def __init__(self, root: str | Path, design: ToolDesign | str, seed: int = 0,
                 fidelity: str | Fidelity = Fidelity.LOW, task: TaskConfig | None = None,
                 settings: LearnerSettings | None = None, checkpoint_every: int | None = None,
                 env_kwargs: dict[str, Any] | None = None):
        self.design = ToolDesign.preset(design) if isinstance(design, str) else design
        self.seed = checks.seed(seed)
        self.folder = Path(root) / self.design.key / f"seed-{self.seed}"
        self.fidelity = Fidelity.parse(fidelity)
        task_fields = {f.name for f in dataclasses.fields(TaskConfig)}
        loose = {k: v for k, v in (env_kwargs or {}).items() if k in task_fields}
        if task is not None and loose:
            raise InputError(f"task: give either a TaskConfig or its fields ({', '.join(sorted(loose))}) in "
                             f"env_kwargs, not both")
        self.task = task if task is not None else TaskConfig.from_dict(loose, "env_kwargs")
        #: other ``gymnasium.make`` arguments (``threads``), not part of the task
        self.env_kwargs = {k: v for k, v in (env_kwargs or {}).items() if k not in task_fields}
        self.settings = settings or LearnerSettings()
        if checkpoint_every is None:
            checkpoint_every = -(-DEFAULT_CHECKPOINT_EVERY // self.settings.n_envs) * self.settings.n_envs
        if checkpoint_every < 1 or checkpoint_every % self.settings.n_envs:
            raise InputError(f"checkpoint_every: {checkpoint_every} must be a positive multiple of n_envs "
                             f"({self.settings.n_envs})")
        self.checkpoint_every = checkpoint_every

    @classmethod
    def from_folder(cls, folder: str | Path, name: str = "run") -> TrainingRun:
        """The run whose checkpoint is in *folder* (``<root>/<design key>/seed-<n>``, even if moved or renamed).

        :param name: what the folder is called in error messages (``ValueError`` for a folder that holds no
            readable checkpoint)."""
        folder = Path(folder)
        if not folder.is_dir():
            raise InputError(f"{name}: {str(folder)!r} is not a folder; give a training run folder "
                             f"(<root>/<design key>/seed-<n>)")
        try:
            state = checkpoint.read(folder)
        except CheckpointError as exc:
            raise InputError(f"{name}: {exc}") from None
        if state is None:
            raise InputError(f"{name}: {folder} holds no training checkpoint ({checkpoint.MANIFEST})")
        try:
            # a checkpoint from before the task was kept has its fields in env_kwargs
            task = TaskConfig.from_dict(state["task"]) if "task" in state else None
            run = cls(folder.parent.parent, ToolDesign.from_dict(state["design"]), state["seed"],
                      fidelity=state["fidelity"], task=task, env_kwargs=state.get("env_kwargs"),
                      settings=LearnerSettings.from_dict(state.get("settings", {}), "settings"),
                      checkpoint_every=state.get("checkpoint_every"))
        except (KeyError, TypeError, ValueError, AttributeError) as exc:
            raise InputError(f"{name}: {folder / checkpoint.MANIFEST} does not describe a training run "
                             f"({type(exc).__name__}: {exc})") from None
        run.folder = folder
        return run

    # ------------------------------------------------------------------------------ state
    def state(self) -> dict[str, Any] | None:
        """The verified checkpoint state, or ``None`` before the first checkpoint."""
        return checkpoint.read(self.folder)

    @property
    def episodes(self) -> int:
        state = self.state()
        return 0 if state is None else int(state["episodes"])

    def make_env(self, **kwargs: Any) -> gym.Env:
        """The training environment (*kwargs*: more ``gymnasium.make`` arguments, e.g. ``render_mode``)."""
        return _make_env(self.design, self.fidelity, self.task, {**self.env_kwargs, **kwargs})

    def make_training_env(self) -> Any:
        """The environments training steps: the env itself for one, else ``n_envs`` of them, each in its own
        process (SB3's ``SubprocVecEnv``; environment *i* is seeded ``seed + i`` by the model)."""
        if self.settings.n_envs == 1:
            return self.make_env()
        from stable_baselines3.common.env_util import make_vec_env
        from stable_baselines3.common.vec_env import SubprocVecEnv

        factory = functools.partial(_make_env, self.design, self.fidelity, self.task, self.env_kwargs)
        return make_vec_env(factory, n_envs=self.settings.n_envs, vec_env_cls=SubprocVecEnv)

    def _new_model(self, env: Any):
        from powder_codesign.train.learners import make_model

        return make_model(self.settings, env, self.seed, self.task.steps, str(self.folder / "tb"))

    def load_model(self, env: Any = None, best: bool = False):
        """The checkpointed model (verified against the manifest), its weights read without unpickling
        (``torch.load(weights_only=True)``); a damaged or mismatched file is a ``CheckpointError``.

        :param best: with the best validated policy's weights (``validate_every``), where the run has one;
            otherwise (and by default, as for resuming) the latest."""
        if self.state() is None:
            raise CheckpointError(f"{self.folder}: no checkpoint to load")
        model = self._new_model(env if env is not None else self.make_env())
        path = checkpoint.file(self.folder, "model.zip")
        try:
            resume.load_weights(model, path)
        except Exception as exc:
            raise CheckpointError(f"{path}: not loadable as this run's {self.settings.algorithm} weights "
                                  f"({type(exc).__name__}: {' '.join(str(exc).split())[:300]})") from None
        if best:
            weights = Validation.load(checkpoint.location(self.folder)).best_weights
            if weights is not None:
                model.policy.load_state_dict(weights)
        return model

    def validation(self) -> Validation:
        """The run's validations (none without ``validate_every``) and its best policy's weights."""
        return Validation.load(checkpoint.location(self.folder)) if self.state() is not None else Validation()

    def controller(self) -> Callable[[np.ndarray], np.ndarray]:
        """The deterministic policy as an observation → action function: the best validated one where the run
        validates (``validate_every``), else the latest."""
        model = self.load_model(best=True)
        return lambda obs: model.predict(obs, deterministic=True)[0]

    # ------------------------------------------------------------------------------ training
    def _check_donor(self, donor: TrainingRun) -> None:
        """A warm start copies networks: the donor's must have this run's shape."""
        changed = self.settings.shape_differences(donor.settings)
        if changed:
            name = changed[0]
            raise InputError(f"warm_start: {donor.folder} was trained with {name} "
                             f"{getattr(donor.settings, name)!r}, this run has {getattr(self.settings, name)!r}; "
                             f"a warm start copies networks of the same shape")

    def check_warm_start(self, donor: TrainingRun, name: str = "warm_start") -> None:
        """A warm start applies only to a run without a checkpoint. On a run that has one it is refused, unless
        it is the donor the run was started from (re-running the command that began a run resumes it): the
        same folder, or one of the same design and seed (the run folder moved)."""
        state = self.state()
        if state is None:
            return
        recorded = state.get("warm_start")
        if recorded is not None:
            was = Path(recorded)
            if was.resolve() == donor.folder.resolve() or was.parts[-2:] == donor.folder.parts[-2:]:
                return
        began = f"began from {recorded}" if recorded else "began without a warm start"
        raise InputError(f"{name}: {donor.folder} cannot apply: {self.folder} already has {state['episodes']} "
                         f"episodes (it {began}) and a warm start only starts a new run; resume it without one "
                         f"or train into another folder")

    def _save(self, model, progress: _Progress, budget: int, warm_start: str | None) -> None:
        self.folder.mkdir(parents=True, exist_ok=True)
        files = checkpoint.new_folder(self.folder, f"episode-{progress.episodes:06d}")
        model.save(files / "model.zip")
        resume.save_buffer(model.replay_buffer, files / "replay_buffer.npz")
        resume.write_rng(files / "rng.json", model)
        text = io.StringIO()
        writer = csv.writer(text)
        writer.writerow(["episode", "material", "error_mg"])
        writer.writerows(progress.errors)
        (files / "curve.csv").write_text(text.getvalue(), encoding="utf-8")
        progress.validation.save(files)
        best = progress.validation.best
        state = {
            "design": self.design.to_dict(), "key": self.design.key, "seed": self.seed, "fidelity": self.fidelity.value,
            "episodes": progress.episodes, "transitions": int(model.replay_buffer.size() * model.replay_buffer.n_envs),
            "timesteps": int(model.num_timesteps), "budget": budget, "warm_start": warm_start,
            "settings": asdict(self.settings), "task": self.task.to_dict(), "env_kwargs": self.env_kwargs,
            "checkpoint_every": self.checkpoint_every,
            "sb3": resume.counters(model),
        }
        if best is not None:
            state["validation"] = {"validations": len(progress.validation.history), "best_episode": best[0],
                                   "best_mg": best[1]}
            picked = progress.validation.picked
            if picked is not None:
                state["validation"].update(policy_episode=picked[0], revalidation_mg=picked[1])
        checkpoint.commit(self.folder, files, state)

    def _read_curve(self) -> list[tuple[int, str, float]]:
        path = checkpoint.file(self.folder, "curve.csv")
        with open(path, newline="") as fh:
            return [(int(r["episode"]), r["material"], float(r["error_mg"])) for r in csv.DictReader(fh)]

    def _resume_model(self, env: Any, state: dict[str, Any]):
        """The model, replay buffer and random streams of the checkpoint, ready to go on training."""
        where = checkpoint.location(self.folder)
        if not (where / "replay_buffer.npz").exists():  # a checkpoint of the older layout: SB3's own loaders
            from stable_baselines3 import SAC

            model = SAC.load(where / "model.zip", env=env, device="cpu")
            model.load_replay_buffer(where / "replay_buffer.pkl")
            return model
        model = self.load_model(env)
        try:
            resume.restore_counters(model, state)
            resume.load_buffer(model.replay_buffer, where / "replay_buffer.npz")
            resume.restore_rng(model, json.loads((where / "rng.json").read_text(encoding="utf-8")))
        except (OSError, KeyError, TypeError, ValueError) as exc:
            raise CheckpointError(f"{where}: the checkpoint cannot be resumed ({type(exc).__name__}: {exc})") from None
        return model

    @staticmethod
    def _copy_buffer(model: Any, donor: TrainingRun) -> None:
        path = checkpoint.location(donor.folder) / "replay_buffer.npz"
        if not path.exists():
            raise InputError(f"warm_start: {donor.folder} has no replay buffer to copy (replay_buffer.npz); train "
                             f"it again with this version, or warm-start without its buffer")
        resume.load_buffer(model.replay_buffer, path)

    def _check_settings(self, state: dict[str, Any]) -> None:
        """A resumed run keeps its learner settings (SB3 restores them from the checkpoint) and its task: others
        are an error."""
        saved = state.get("settings") or {}  # none in a checkpoint from before settings were kept
        wanted = json.loads(json.dumps(asdict(self.settings)))
        changed = sorted(k for k in wanted if k in saved and saved[k] != wanted[k])
        if changed:
            raise InputError(f"settings: {', '.join(f'{k} {saved.get(k)!r} -> {wanted[k]!r}' for k in changed)} "
                             f"differ from those {self.folder} was trained with; resume with the same settings "
                             f"or train into another folder")
        if state.get("fidelity", self.fidelity.value) != self.fidelity.value:
            raise InputError(f"fidelity: {state['fidelity']!r} -> {self.fidelity.value!r} differs from the fidelity "
                             f"{self.folder} was trained in; resume with the same fidelity or train into another "
                             f"folder")
        task = state.get("task")
        if task is not None:  # a field added since the checkpoint was written takes its default
            task = TaskConfig.from_dict(task).to_dict()
        if task is not None and task != self.task.to_dict():
            wanted = self.task.to_dict()
            changed = sorted(k for k, v in wanted.items() if task.get(k) != v)
            raise InputError(f"task: {', '.join(f'{k} {task.get(k)!r} -> {wanted[k]!r}' for k in changed)} differ "
                             f"from the task {self.folder} was trained on; resume with the same task or train into "
                             f"another folder")

    def _demonstrate(self, model: Any, done: _Progress, budget: int,
                     on_episode: Callable[[int, float], None] | None) -> None:
        """A fresh run's demonstration episodes (``settings.demonstration_episodes``) into its replay buffer."""
        episodes = self.settings.demonstration_episodes
        if not episodes:
            return
        if budget < episodes:
            raise InputError(f"budget_episodes: {budget} is below demonstration_episodes ({episodes}), which a "
                             f"run starts with")
        from powder_codesign.train.demonstrations import add_demonstrations

        def record(material: str, error_mg: float) -> None:
            done.episodes += 1
            done.errors.append((done.episodes, material, error_mg))
            if on_episode is not None:
                on_episode(done.episodes, done.recent_error())

        add_demonstrations(model, self.make_env, episodes, self.settings.demonstration_noise, self.seed, record)

    def _validate(self, model: Any, done: _Progress, label: str, show: bool) -> None:
        """Score the deterministic policy on the validation episodes (``validate_every``)."""
        score = done.validation.validate(model, done.episodes, self.design, self.fidelity, self.task,
                                         self.settings.validation_episodes, keep=self.settings.revalidate_best)
        model.logger.record("weighing/validation_mg", score)
        if show:
            best_episodes, best_mg = done.validation.best  # type: ignore[misc]
            stderr_log(f"[{label}] episode {done.episodes}: validation L {score:.2f} mg (best {best_mg:.2f} mg, "
                       f"episode {best_episodes})")

    def _revalidate(self, model: Any, done: _Progress, label: str, show: bool) -> None:
        """At the budget: re-validate the best validated candidates on fresh episodes (``revalidate_best``)."""
        if self.settings.revalidate_best < 2:
            return

        def log(episode: int, score: float) -> None:
            if show:
                stderr_log(f"[{label}] re-validation of the policy of episode {episode}: L {score:.2f} mg")

        picked = done.validation.revalidate(model.policy, self.design, self.fidelity, self.task,
                                            self.settings.revalidation_episodes, log)
        if picked is not None:
            model.logger.record("weighing/revalidation_mg", picked[1])
            if show:
                stderr_log(f"[{label}] its policy: episode {picked[0]}, re-validation L {picked[1]:.2f} mg")

    def train(self, budget_episodes: int, warm_start: TrainingRun | None = None, progress: bool = True,
              on_episode: Callable[[int, float], None] | None = None, callbacks: Any = None,
              warm_start_buffer: bool = False) -> dict[str, Any]:
        """Train until *budget_episodes* episodes in all, resuming from the checkpoint if there is one.

        :param budget_episodes: episodes in all (a multiple of ``settings.n_envs``).
        :param warm_start: a trained run (usually of a similar design) whose networks start this one (only
            for a run without a checkpoint, else refused unless it is the donor the run began from:
            :meth:`check_warm_start`; no demonstrations are played; same algorithm and widths).
        :param warm_start_buffer: also start from *warm_start*'s replay buffer (its transitions, of its own
            design), so that the first updates do not fit a buffer of a few transitions; without it the buffer
            starts empty (paper Algorithm 1).
        :param progress: log a line every 10 episodes.
        :param on_episode: called after each episode with the episodes done and the mean final error of the
            last 20 (mg): for a progress bar.
        :param callbacks: more SB3 callbacks (one ``BaseCallback`` or a list), called after the run's own
            bookkeeping on every environment step; one that returns ``False`` stops training at the next
            checkpoint (never inside an episode).
        :returns: the checkpoint state.
        """
        from stable_baselines3.common.callbacks import BaseCallback, CallbackList

        class _DeferredStop(CallbackList):
            """The caller's callbacks; one that returns ``False`` stops training at the next checkpoint, so a
            run never stops inside an episode (it could not resume to the episodes it would have had)."""

            stop_requested = False

            def _on_step(self) -> bool:
                if not super()._on_step():
                    self.stop_requested = True
                return True

        n_envs = self.settings.n_envs
        checks.count(budget_episodes, "budget_episodes", checks.MAX_EPISODES)
        if budget_episodes % n_envs:
            raise InputError(f"budget_episodes: {budget_episodes!r} must be a positive multiple of n_envs ({n_envs})")
        extra = [] if callbacks is None else list(callbacks) if isinstance(callbacks, (list, tuple)) else [callbacks]
        if not all(isinstance(c, BaseCallback) for c in extra):
            raise InputError(f"callbacks: {callbacks!r} must be a stable_baselines3 BaseCallback or a list of them")
        if warm_start is not None:
            self._check_donor(warm_start)
        with run_folder(self.folder, "run folder"):  # no second job trains this run while this one does
            return self._train(budget_episodes, warm_start, progress, on_episode, _DeferredStop(extra),
                               warm_start_buffer)

    def _train(self, budget_episodes: int, warm_start: TrainingRun | None, progress: bool,
               on_episode: Callable[[int, float], None] | None, theirs: Any, warm_start_buffer: bool
               ) -> dict[str, Any]:
        import torch
        from stable_baselines3.common.callbacks import CallbackList

        torch.set_num_threads(self.settings.torch_threads)
        state = self.state()
        if state is not None:
            self._check_settings(state)
            if warm_start is not None:
                self.check_warm_start(warm_start)
            if state["episodes"] > budget_episodes:
                raise InputError(f"budget_episodes: {budget_episodes} is below the {state['episodes']} episodes "
                                 f"this run already has ({self.folder})")
            if state["episodes"] == budget_episodes:
                return state
        env = self.make_training_env()
        if state is not None:
            model = self._resume_model(env, state)
            done = _Progress(int(state["episodes"]), budget_episodes, self._read_curve(),
                             Validation.load(checkpoint.location(self.folder)))
            source = state.get("warm_start")
        else:
            model = self._new_model(env)
            source = None
            if warm_start is not None:
                donor = warm_start.load_model(best=True)
                model.policy.load_state_dict(donor.policy.state_dict())
                source = str(warm_start.folder)
                if warm_start_buffer:
                    self._copy_buffer(model, warm_start)
            done = _Progress(0, budget_episodes)
            if warm_start is None:  # a warm-started policy doses already: demonstrations would only cost episodes
                self._demonstrate(model, done, budget_episodes, on_episode)
        label = f"{self.design.key} seed {self.seed}"
        callback = CallbackList([_callback(done, label, progress, on_episode, self.settings.torch_threads), theirs])
        every = self.settings.validate_every
        try:
            while done.episodes < budget_episodes:
                chunk = min(self.checkpoint_every - done.episodes % self.checkpoint_every,
                            budget_episodes - done.episodes)
                if every:
                    chunk = min(chunk, every - done.episodes % every)
                model.learn(total_timesteps=chunk * self.task.steps, callback=callback,
                            reset_num_timesteps=False, tb_log_name=self.settings.algorithm, progress_bar=False)
                if every and done.episodes % every == 0:
                    self._validate(model, done, label, progress)
                if done.episodes == budget_episodes:
                    self._revalidate(model, done, label, progress)
                self._save(model, done, budget_episodes, source)
                if theirs.stop_requested:
                    break
        finally:
            env.close()
        return self.state()  # type: ignore[return-value]


def _make_env(design: ToolDesign, fidelity: Fidelity, task: TaskConfig, env_kwargs: dict[str, Any]) -> gym.Env:
    """One training environment (a module-level function: a subprocess unpickles it)."""
    return gym.make(ENV_ID, design=design, fidelity=fidelity, task=task, **env_kwargs)


def train(design: ToolDesign | str, budget_episodes: int, root: str | Path = "runs/train", seed: int = 0,
          **kwargs: Any) -> TrainingRun:
    """Train (or resume) the run of *design* and *seed* to *budget_episodes*; see :class:`TrainingRun`."""
    progress = kwargs.pop("progress", True)
    warm_start = kwargs.pop("warm_start", None)
    run = TrainingRun(root, design, seed, **kwargs)
    run.train(budget_episodes, warm_start=warm_start, progress=progress)
    return run
