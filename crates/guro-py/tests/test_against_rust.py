"""Python and the Rust CLI give the same trajectories for the same seeds and actions."""

import os

import numpy as np
import pytest

import guro


def test_standing_matches_guro_sim(run_guro):
    for task, seed in [("uneven", 3), ("stairs", 1)]:
        rust = run_guro("sim", "--task", task, "--seed", str(seed), "--seconds", "1", "--policy", "stand")
        env = guro.make(task, seed=seed, seconds=1.0)
        env.reset(seed=seed)
        done, total = False, 0.0
        while not done:
            _, reward, terminated, truncated, info = env.step(np.zeros(12))
            total += reward
            done = terminated or truncated
        assert info["episode"]["return"] == rust["return"]
        assert info["episode"]["progress_m"] == rust["progress_m"]
        assert info["episode"]["length"] == rust["length"]


def test_the_teacher_driving_the_env_matches_guro_mpc(run_guro):
    settings = dict(samples=16, horizon=8, iterations=2)
    rust = run_guro(
        "mpc", "--task", "flat", "--seed", "2", "--seconds", "0.3",
        "--samples", "16", "--horizon", "8", "--iterations", "2",
    )
    env = guro.make("flat", seed=2, seconds=0.3)
    teacher = guro.Mppi("flat", seed=2, seconds=0.3, **settings)
    env.reset(seed=2)
    done = False
    while not done:
        plan = teacher.plan(env.unwrapped.state(), env.unwrapped.last_action())
        assert plan.actions.shape == (8, 12) and plan.states.shape[0] == 9 and plan.costs.shape == (8,)
        _, _, terminated, truncated, info = env.step(plan.action)
        done = terminated or truncated
    assert info["episode"]["return"] == rust["return"]
    assert info["episode"]["length"] == rust["length"]


@pytest.mark.parametrize("algo, config", [("dt", "smoke.toml"), ("sac", "smoke-sac.toml"), ("ensemble", "smoke.toml")])
def test_a_trained_policy_acts_as_guro_eval(run_guro, repo_root, tmp_path, algo, config):
    runs = [tmp_path / "run", tmp_path / "run-seed1"][: 2 if algo == "ensemble" else 1]
    for seed, run in enumerate(runs):
        args = ["train", "--task", "flat", "--config", os.path.join(repo_root, "configs", config), "--out", str(run)]
        if algo == "sac":
            args += ["--algo", algo]
        run_guro(*args, "--seed", str(seed))
    checkpoints = [a for run in runs for a in ("--checkpoint", str(run))]
    rust = run_guro("eval", *checkpoints, "--task", "flat", "--episodes", "2", "--seconds", "0.3", "--no-references")
    policy = guro.load_policy(runs if algo == "ensemble" else runs[0], task="flat", seconds=0.3)
    assert policy.algo == algo == rust["policy"] and policy.target_return == rust["target_return"]
    assert policy.paths == [m["checkpoint"] for m in rust["members"]]
    env = guro.make("flat", seed=0, seconds=0.3)
    for i, expected in enumerate(rust["per_episode"]):
        # guro eval --seed 0 runs the world seeds EVAL_SEED_BASE (2^40) + i
        obs, info = env.reset(seed=(1 << 40) + i)
        policy.reset()
        reward, done = 0.0, False
        while not done:
            action = policy.act(obs, reward, info["time"])
            obs, reward, terminated, truncated, info = env.step(action)
            done = terminated or truncated
        assert info["episode"] == expected


def test_bad_checkpoints_and_settings_raise(tmp_path):
    junk = tmp_path / "model.ckpt"
    junk.write_bytes(b"garbage")
    with pytest.raises(ValueError, match="model.ckpt"):
        guro.load_policy(junk, task="flat")
    with pytest.raises(ValueError, match="samples"):
        guro.Mppi("flat", samples=0)
    with pytest.raises(ValueError, match="smaples"):
        guro.Mppi("flat", smaples=8)
    with pytest.raises(ValueError, match=r"state has shape"):
        guro.Mppi("flat").plan(np.zeros(3))
