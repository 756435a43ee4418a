"""GuRO-rs from Python.

The AlienGo tasks of GuRO-rs as Gymnasium environments, stepped by MuJoCo 3.17 in Rust, the MPPI
teacher, and checkpoints written by ``guro train`` as policies::

    import guro

    env = guro.make("flat", seed=0)                 # a gymnasium.Env
    obs, info = env.reset(seed=0)                    # the state `guro sim --seed 0` starts from
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())

    envs = guro.make_vec("flat", num_envs=8, seed=0)  # a gymnasium.vector.VectorEnv, all cores

    teacher = guro.Mppi("flat", seed=0)              # GuRO's teacher, MPPI defaults
    plan = teacher.plan(env.unwrapped.state(), env.unwrapped.last_action())
    plan.action, plan.actions, plan.states           # now, the horizon, the prediction

    policy = guro.load_policy("runs/flat", task="flat")
    action = policy.act(obs, reward=0.0, time=info["time"])

The environments are also registered with Gymnasium as ``guro/<task>-v0`` (``guro/flat-v0``,
``guro/incline-v0``, ...). Bad arguments raise ``ValueError`` with GuRO-rs' message.
"""

from ._guro import MUJOCO_VERSION, TASK_NAMES, __version__
from .env import GuroEnv, GuroVectorEnv, make, make_vec
from .policy import Policy, load_policy
from .teacher import Mppi, Plan

__all__ = [
    "MUJOCO_VERSION",
    "TASK_NAMES",
    "GuroEnv",
    "GuroVectorEnv",
    "Mppi",
    "Plan",
    "Policy",
    "__version__",
    "load_policy",
    "make",
    "make_vec",
]


def _register() -> None:
    import gymnasium

    for name in TASK_NAMES:
        env_id = f"guro/{name}-v0"
        if env_id not in gymnasium.registry:
            gymnasium.register(id=env_id, entry_point="guro.env:GuroEnv", kwargs={"task": name})


_register()
