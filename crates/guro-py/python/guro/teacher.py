"""The MPPI teacher."""

from __future__ import annotations

import json
import os
from typing import Any, Dict, NamedTuple, Optional, Union

import numpy as np

from . import _guro
from ._util import TaskConfig, array, floats, overrides


class Plan(NamedTuple):
    """One control step of planning."""

    action: np.ndarray
    """The action to apply now, ``(act_dim,)``."""
    actions: np.ndarray
    """The planned actions, ``(horizon, act_dim)``."""
    states: np.ndarray
    """Predicted full states, ``(horizon + 1, state_dim)``; row 0 is the state planned from."""
    observations: np.ndarray
    """Predicted observations, ``(horizon + 1, obs_dim)``."""
    costs: np.ndarray
    """Predicted stage costs along the plan, ``(horizon,)``."""
    base_path: np.ndarray
    """Predicted base position, ``(horizon + 1, 3)``."""
    physics_steps: int
    """Physics steps simulated to make the plan."""


class Mppi:
    """GuRO's teacher: MPPI (guro-mpc) on a task, with its default settings unless overridden.

    ``settings`` are fields of guro_mpc::MppiConfig (``samples=64``, ``horizon=25``,
    ``iterations=10``, ``noise_std=...``, ...); ``config`` a TOML file of them. ``seed`` picks
    the terrain and the planner's random stream, as ``guro mpc --seed`` does, so driving
    ``GuroEnv(task, seed)`` with ``plan(env.state(), env.last_action()).action`` repeats ``guro
    mpc`` exactly. Call ``plan`` once per executed control step (it warm-starts from the last
    plan) and ``reset`` between episodes.
    """

    def __init__(
        self,
        task: str = "flat",
        seed: int = 0,
        *,
        seconds: float = 10.0,
        task_config: TaskConfig = None,
        robot: Optional[str] = None,
        config: Union[None, str, "os.PathLike[str]"] = None,
        **settings: Any,
    ) -> None:
        file, text = overrides(task_config, "task_config")
        chosen = {k: v for k, v in settings.items() if v is not None}
        self._core = _guro.Mppi(
            task,
            seed,
            seconds,
            file,
            text,
            robot,
            None if config is None else os.fspath(config),
            json.dumps(chosen) if chosen else None,
        )

    @property
    def config(self) -> Dict[str, Any]:
        """The resolved settings."""
        return json.loads(self._core.config)

    def plan(self, state, last_action=None) -> Plan:
        """Plans from `state` (``GuroEnv.state()``); `last_action` is the action applied in the
        previous control step (``GuroEnv.last_action()``; zeros if omitted)."""
        core, task = self._core, self._core.task
        last = None if last_action is None else floats("last_action", last_action, (task.act_dim,))
        action, actions, states, observations, costs, base_path, steps = core.plan(
            floats("state", state, (task.state_dim,)), last
        )
        t = core.horizon
        return Plan(
            action=array(action, (task.act_dim,)),
            actions=array(actions, (t, task.act_dim)),
            states=array(states, (t + 1, task.state_dim)),
            observations=array(observations, (t + 1, task.obs_dim)),
            costs=array(costs, (t,)),
            base_path=array(base_path, (t + 1, 3)),
            physics_steps=int(steps),
        )

    def reset(self) -> None:
        """Forgets the warm start (before a new episode)."""
        self._core.reset()
