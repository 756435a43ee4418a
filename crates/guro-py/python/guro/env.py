"""The tasks as Gymnasium environments."""

from __future__ import annotations

import json
from typing import Any, Dict, Iterable, Optional, Union

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from . import _guro
from ._util import TaskConfig, array, flags, floats, overrides

_NO_RENDERER = (
    "render_mode={!r}: this build of guro has no MuJoCo offscreen renderer (it needs an OpenGL "
    "context, which GuRO-rs does not link); write an MCAP log with `guro sim --log run.mcap` and "
    "open it in Foxglove instead"
)


def _spaces(task: "_guro.TaskInfo"):
    """(observation space, action space, frames per second) of one world of `task`."""
    obs = spaces.Box(-np.inf, np.inf, (task.obs_dim,), np.float64)
    act = spaces.Box(-1.0, 1.0, (task.act_dim,), np.float64)
    return obs, act, round(1.0 / task.ctrl_dt)


class GuroEnv(gym.Env):
    """One AlienGo world of a GuRO-rs task (``guro.TASK_NAMES``) as a ``gymnasium.Env``.

    Observations are the task's (proprioception, command, terrain scan) as float64; actions are
    joint-target offsets in [-1, 1]^12 (float64). ``seed`` picks the terrain (as ``guro sim
    --seed`` does) and the first episode's start; ``reset(seed=s)`` starts from the state ``guro
    sim --seed s`` starts from, ``reset()`` continues the world's own random stream. An episode
    ends by a fall (``terminated``) or after ``seconds`` (``truncated``); its metrics (return,
    mean reward, progress, success, fell, length) come in ``info["episode"]`` at the last step.
    Every ``info`` carries the episode ``time`` (s), which a residual policy needs.
    """

    metadata: Dict[str, Any] = {"render_modes": []}

    def __init__(
        self,
        task: str = "flat",
        seed: int = 0,
        seconds: float = 10.0,
        task_config: TaskConfig = None,
        robot: Optional[str] = None,
        render_mode: Optional[str] = None,
    ) -> None:
        if render_mode is not None:
            raise ValueError(_NO_RENDERER.format(render_mode))
        file, text = overrides(task_config, "task_config")
        self._core = _guro.Env(task, seed, seconds, file, text, robot)
        self.task, self.task_seed, self.seconds = task, seed, seconds
        self.task_config, self.robot = task_config, robot
        self.render_mode = None
        self.observation_space, self.action_space, fps = _spaces(self._core.task)
        self.metadata = {"render_modes": [], "render_fps": fps}

    @property
    def description(self) -> str:
        """What the task asks of the robot."""
        return self._core.task.description

    @property
    def ctrl_dt(self) -> float:
        """Control period (s)."""
        return self._core.task.ctrl_dt

    @property
    def max_steps(self) -> int:
        """Control steps in a full episode."""
        return self._core.task.max_steps

    @property
    def config(self) -> Dict[str, Any]:
        """The task's resolved configuration (guro_sim::LocomotionConfig)."""
        return json.loads(self._core.task.config)

    def reset(self, *, seed: Optional[int] = None, options: Optional[Dict[str, Any]] = None):
        super().reset(seed=seed)
        obs = array(self._core.reset(seed), self.observation_space.shape)
        return obs, self._info()

    def step(self, action):
        data = floats("action", action, self.action_space.shape)
        obs, reward, terminated, truncated, metrics = self._core.step(data)
        info = self._info()
        if metrics is not None:
            info["episode"] = json.loads(metrics)
        return array(obs, self.observation_space.shape), float(reward), bool(terminated), bool(truncated), info

    def state(self) -> np.ndarray:
        """The full simulation state (MuJoCo's mjSTATE_INTEGRATION), what ``Mppi.plan`` takes."""
        return array(self._core.state(), (self._core.task.state_dim,))

    def last_action(self) -> np.ndarray:
        """The action applied in the previous control step (zeros at an episode's start)."""
        return array(self._core.last_action(), self.action_space.shape)

    def _info(self) -> Dict[str, Any]:
        return {"time": self._core.time(), "episode_step": self._core.episode_step()}


class GuroVectorEnv(VectorEnv):
    """``num_envs`` worlds of one task stepped together in Rust, on all cores, with the GIL
    released (guro-sim's ``Worlds``).

    World ``i`` is seeded ``seed + i`` (Gymnasium's convention), so it follows exactly the
    trajectory of ``GuroEnv(task, seed=seed)`` reset with ``seed + i``. Worlds reset themselves
    in the step their episode ends (``AutoresetMode.SAME_STEP``): that step returns the new
    episode's first observation, with the last one in ``info["final_obs"]`` and the finished
    episode's metrics in ``info["final_info"]["episode"]``.
    """

    metadata: Dict[str, Any] = {"autoreset_mode": AutoresetMode.SAME_STEP, "render_modes": []}

    def __init__(
        self,
        task: str = "flat",
        num_envs: int = 8,
        seed: int = 0,
        seconds: float = 10.0,
        task_config: TaskConfig = None,
        robot: Optional[str] = None,
    ) -> None:
        if num_envs < 1:
            raise ValueError(f"num_envs must be at least 1, got {num_envs}")
        file, text = overrides(task_config, "task_config")
        self._core = _guro.VecEnv(task, [seed + i for i in range(num_envs)], seconds, seed, file, text, robot)
        self.task, self.num_envs = task, num_envs
        self.render_mode = None
        self.single_observation_space, self.single_action_space, fps = _spaces(self._core.task)
        self.metadata = {**self.metadata, "render_fps": fps}
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self._obs_shape = (num_envs, *self.single_observation_space.shape)

    def reset(self, *, seed: Union[None, int, Iterable[int]] = None, options: Optional[Dict[str, Any]] = None):
        if seed is None:
            seeds = None
        elif isinstance(seed, (int, np.integer)):
            seeds = [int(seed) + i for i in range(self.num_envs)]
            self._np_random, self._np_random_seed = gym.utils.seeding.np_random(int(seed))
        else:
            seeds = [int(s) for s in seed]
        return array(self._core.reset(seeds), self._obs_shape), {}

    def step(self, actions):
        data = floats("actions", actions, self.action_space.shape)
        obs, rewards, terminated, truncated, final_obs, finished = self._core.step(data)
        obs = array(obs, self._obs_shape)
        terminated, truncated = flags(terminated), flags(truncated)
        infos: Dict[str, Any] = {}
        if finished:
            last = array(final_obs, self._obs_shape)
            for i, metrics in finished:
                env_info = {"final_obs": last[i], "final_info": {"episode": json.loads(metrics)}}
                infos = self._add_info(infos, env_info, i)
        return obs, array(rewards, (self.num_envs,)), terminated, truncated, infos


def make(task: str = "flat", seed: int = 0, **kwargs: Any) -> GuroEnv:
    """``GuroEnv(task, seed, ...)``: one world of `task` (see ``guro.TASK_NAMES``)."""
    return GuroEnv(task, seed=seed, **kwargs)


def make_vec(task: str = "flat", num_envs: int = 8, seed: int = 0, **kwargs: Any) -> GuroVectorEnv:
    """``GuroVectorEnv(task, num_envs, seed, ...)``: `num_envs` worlds stepped in parallel."""
    return GuroVectorEnv(task, num_envs=num_envs, seed=seed, **kwargs)
