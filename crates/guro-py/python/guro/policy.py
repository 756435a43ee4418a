"""Checkpoints written by ``guro train`` as policies."""

from __future__ import annotations

import os
from typing import List, Optional, Sequence, Union

import numpy as np

from . import _guro
from ._util import TaskConfig, array, floats, overrides


PathLike = Union[str, "os.PathLike[str]"]


class Policy:
    """A trained policy acting on a task: GuRO's or Online-DT's Decision Transformer, or a SAC
    or TRPO network, executing the deterministic action ``guro eval`` executes; or several of
    them acting together (an ensemble: the mean of their actions).

    A Decision Transformer keeps its context (the last K observations, actions and
    returns-to-go) between calls, so call ``reset`` at the start of each episode and ``act``
    once per control step::

        env = guro.make("flat", seed=100)
        policy = guro.load_policy("runs/flat", task="flat")
        obs, info = env.reset(seed=100)
        policy.reset()
        reward, done = 0.0, False
        while not done:
            action = policy.act(obs, reward, info["time"])
            obs, reward, terminated, truncated, info = env.step(action)
            done = terminated or truncated
    """

    def __init__(self, core: "_guro.Policy") -> None:
        self._core = core

    @property
    def algo(self) -> str:
        """Which learner wrote it: ``dt`` (GuRO), ``odt``, ``sac`` or ``trpo``; ``ensemble``
        for several."""
        return self._core.algo

    @property
    def action_space(self) -> str:
        """``full`` or ``residual`` (the output is a correction to the task's feedforward)."""
        return self._core.action_space

    @property
    def target_return(self) -> Optional[float]:
        """The return-to-go a Decision Transformer is conditioned on (None for an MLP or an
        ensemble)."""
        return self._core.target_return

    @property
    def path(self) -> str:
        """The checkpoint file read (an ensemble's first member's)."""
        return self._core.path

    @property
    def paths(self) -> List[str]:
        """The checkpoint files read, one per member."""
        return self._core.paths

    def reset(self) -> None:
        """Starts a new episode."""
        self._core.reset()

    def act(self, observation, reward: float, time: float) -> np.ndarray:
        """The action for `observation` at episode time `time` (s, ``info["time"]``); `reward`
        is the reward of the previous step (0 at the first)."""
        core, task = self._core, self._core.task
        data = floats("observation", observation, (task.obs_dim,))
        return array(core.act(data, float(reward), float(time)), (task.act_dim,))


def load_policy(
    path: Union[PathLike, Sequence[PathLike]],
    task: str,
    *,
    seed: int = 0,
    seconds: float = 10.0,
    task_config: TaskConfig = None,
    target_return: Optional[float] = None,
) -> Policy:
    """Reads the checkpoint at `path` (``model.ckpt``, ``average.ckpt``, ``policy.ckpt``, a
    checkpoint folder or a run folder) for `task`; its sizes must be the task's. A list of
    paths is an ensemble, as ``guro eval`` with several ``--checkpoint``: the members act on the
    same observations and the mean of their actions is executed::

        policy = guro.load_policy(["runs/uneven-s0", "runs/uneven-s1", "runs/uneven-s2"], task="uneven")
    """
    file, text = overrides(task_config, "task_config")
    paths = [path] if isinstance(path, (str, os.PathLike)) else list(path)
    return Policy(_guro.Policy([os.fspath(p) for p in paths], task, seed, seconds, file, text, target_return))
