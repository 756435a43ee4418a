"""The environments: Gymnasium's checker, the vector env against single ones, bad input."""

import math

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import guro


@pytest.mark.parametrize("task", guro.TASK_NAMES)
@pytest.mark.filterwarnings("ignore:.*Box observation space (minimum|maximum) value is:UserWarning")
def test_check_env_passes_on_every_task(task):
    env = guro.make(task, seed=1, seconds=0.5)
    check_env(env, skip_render_check=True)
    assert env.observation_space.shape == (env.unwrapped._core.task.obs_dim,)
    assert env.action_space.shape == (12,)


def test_registered_with_gymnasium():
    env = gymnasium.make("guro/uneven-v0", seed=2, seconds=0.2)
    obs, info = env.reset(seed=2)
    direct, _ = guro.make("uneven", seed=2, seconds=0.2).reset(seed=2)
    np.testing.assert_array_equal(obs, direct)
    assert info["time"] == 0.0


def test_an_episode_ends_with_its_metrics_and_needs_a_reset():
    env = guro.make("flat", seed=0, seconds=0.1)  # 5 control steps
    env.reset(seed=0)
    for step in range(5):
        obs, reward, terminated, truncated, info = env.step(np.zeros(12))
        assert math.isfinite(reward)
        assert info["episode_step"] == step + 1
    assert truncated and not terminated
    assert info["episode"]["length"] == 5 and not info["episode"]["fell"]
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(12))
    env.reset()
    env.step(np.zeros(12))


def test_reset_with_a_seed_repeats_and_without_one_moves_on():
    env = guro.make("uneven", seed=4, seconds=0.2)
    first, _ = env.reset()
    again, _ = env.reset(seed=4)
    np.testing.assert_array_equal(first, again)  # the constructor's seed is the first episode's
    other, _ = env.reset()
    assert not np.array_equal(first, other)


def test_the_vector_env_equals_single_envs():
    n, seed, steps = 3, 10, 40
    vec = guro.make_vec("uneven", num_envs=n, seed=seed, seconds=0.3)  # 15-step episodes: 2 auto-resets
    singles = [guro.make("uneven", seed=seed, seconds=0.3) for _ in range(n)]
    obs, _ = vec.reset(seed=seed)
    single_obs = [e.reset(seed=seed + i)[0] for i, e in enumerate(singles)]
    np.testing.assert_array_equal(obs, np.stack(single_obs))
    rng = np.random.default_rng(0)
    ended = 0
    for _ in range(steps):
        actions = rng.uniform(-0.3, 0.3, size=(n, 12))
        obs, rewards, terminated, truncated, infos = vec.step(actions)
        for i, env in enumerate(singles):
            o, r, term, trunc, info = env.step(actions[i])
            assert r == rewards[i] and term == terminated[i] and trunc == truncated[i]
            if term or trunc:
                ended += 1
                np.testing.assert_array_equal(infos["final_obs"][i], o)
                assert infos["final_info"]["episode"]["return"][i] == info["episode"]["return"]
                o, _ = env.reset()
            np.testing.assert_array_equal(obs[i], o)
    assert ended >= n * 2


def test_vector_env_spaces_and_autoreset_mode():
    vec = guro.make_vec("flat", num_envs=4, seed=0, seconds=0.2)
    assert vec.metadata["autoreset_mode"] == gymnasium.vector.AutoresetMode.SAME_STEP
    assert vec.observation_space.shape == (4, vec.single_observation_space.shape[0])
    obs, _ = vec.reset(seed=0)
    assert vec.observation_space.contains(obs)
    vec.step(vec.action_space.sample())


@pytest.mark.parametrize(
    "make, match",
    [
        (lambda: guro.make("moon"), "moon"),
        (lambda: guro.make("flat", seconds=float("nan")), "seconds"),
        (lambda: guro.make("flat", task_config={"terrain": {"frction": 0.4}}), "frction"),
        (lambda: guro.make("flat", task_config="/nonexistent/task.toml"), "/nonexistent/task.toml"),
        (lambda: guro.make("flat", render_mode="rgb_array"), "offscreen renderer"),
        (lambda: guro.make_vec("flat", num_envs=0), "num_envs"),
        (lambda: guro.make_vec("moon", num_envs=2), "moon"),
    ],
)
def test_bad_arguments_raise_value_errors_with_the_message(make, match):
    with pytest.raises(ValueError, match=match):
        make()


def test_bad_actions_raise_value_errors():
    env = guro.make("flat", seconds=0.2)
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"shape \(11,\); expected \(12,\)"):
        env.step(np.zeros(11))
    nan = np.zeros(12)
    nan[3] = np.nan
    with pytest.raises(ValueError, match=r"action\[3\] is NaN"):
        env.step(nan)
    with pytest.raises(ValueError, match="actions"):
        guro.make_vec("flat", num_envs=2, seconds=0.2).step(np.full((2, 12), np.inf))
    # the env is still usable after refusing them
    env.step(np.zeros(12))


def test_a_task_config_changes_the_world():
    icy = guro.make("incline", seed=0, task_config={"terrain": {"friction": 0.3}})
    assert icy.config["terrain"]["friction"] == 0.3
    assert guro.make("incline", seed=0).config["terrain"]["friction"] == 0.5
