"""Runs a coachnet policy file (JSON) in PyBullet's locomotion environments, the physics and
rules rl-baselines3-zoo's reference figures were measured in.

    python pybullet_eval.py --policy policy.json [--episodes 50] [--seed-start 1000000]

Prints JSON: mean return, forward distance (m, the torso's x at the end minus at the reset),
failures (episodes that end before the 1,000-step limit), the mean sum of each reward term, and
the failures and mean length under Roboschool's rule that an episode ends at its first step with
an alive bonus of -1 (which PyBullet's HalfCheetah does not apply), and the mean return up to
there with Roboschool's joints-at-limit cost (-0.2 per joint and step, PyBullet's is -0.1); all
with the mean action clipped to
[-1, 1], as `coachnet eval` acts. The input is built as coachnet builds it: the observation,
the time feature `1 - t / 1000` if the file has one, then `(x - mean) / sqrt(var + 1e-8)`
clipped to the file's clip. Needs numpy, pybullet and gym 0.26 (for pybullet_envs).
"""

import argparse
import importlib.util
import json
import sys
import types

import numpy as np

# pybullet_envs' __init__ registers its environments with an older gym's registry API; the
# environment classes themselves work with gym 0.26, so the package is entered without it.
if "pybullet_envs" not in sys.modules:
    _package = types.ModuleType("pybullet_envs")
    _package.__path__ = importlib.util.find_spec("pybullet_envs").submodule_search_locations
    sys.modules["pybullet_envs"] = _package
import pybullet_envs.gym_locomotion_envs as envs  # noqa: E402

ENVS = {
    "hopper": envs.HopperBulletEnv,
    "walker2d": envs.Walker2DBulletEnv,
    "halfcheetah": envs.HalfCheetahBulletEnv,
}
STEP_LIMIT = 1000
TERM_NAMES = ["alive", "progress", "electricity", "joints_at_limit", "feet_collision"]


class Policy:
    def __init__(self, spec):
        self.layers = [
            (np.asarray(layer["weight"], dtype=np.float64), np.asarray(layer["bias"], dtype=np.float64))
            for layer in spec["actor"]
        ]
        self.relu = spec["activation"] == "relu"
        self.time_feature = spec.get("time_feature", False)
        norm = spec.get("observation_normalization")
        self.norm = None
        if norm:
            self.norm = (np.asarray(norm["mean"]), np.sqrt(np.asarray(norm["var"]) + 1e-8), norm["clip"])

    def act(self, obs, steps_taken):
        x = np.asarray(obs, dtype=np.float64)
        if self.time_feature:
            x = np.append(x, 1.0 - steps_taken / STEP_LIMIT)
        if self.norm:
            mean, std, clip = self.norm
            x = np.clip((x - mean) / std, -clip, clip)
        for i, (w, b) in enumerate(self.layers):
            x = w @ x + b
            if i + 1 < len(self.layers):
                x = np.maximum(x, 0.0) if self.relu else np.tanh(x)
        return np.clip(x, -1.0, 1.0)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--policy", required=True)
    parser.add_argument("--episodes", type=int, default=50)
    parser.add_argument("--seed-start", type=int, default=1_000_000)
    args = parser.parse_args()
    with open(args.policy) as f:
        spec = json.load(f)
    policy = Policy(spec)
    env = ENVS[spec["env"]]()
    returns, distances, lengths, first_failures, roboschool_returns = [], [], [], [], []
    terms = np.zeros(len(TERM_NAMES))
    for episode in range(args.episodes):
        env.seed(args.seed_start + episode)
        obs = env.reset()
        start_x = env.robot.body_xyz[0]
        total, steps, done, first_failure = 0.0, 0, False, None
        roboschool_total = 0.0
        while not done and steps < STEP_LIMIT:
            obs, reward, done, _ = env.step(policy.act(obs, steps))
            total += reward
            steps += 1
            terms += np.asarray(env.rewards)
            if first_failure is None:
                # Roboschool's joints-at-limit cost is -0.2 per joint where PyBullet's is -0.1.
                roboschool_total += reward + env.rewards[3]
            if env.rewards[0] < 0 and first_failure is None:
                first_failure = steps
        returns.append(total)
        distances.append(env.robot.body_xyz[0] - start_x)
        lengths.append(steps)
        first_failures.append(first_failure)
        roboschool_returns.append(roboschool_total)
    failures = sum(1 for n in lengths if n < STEP_LIMIT)
    # PyBullet's HalfCheetah never ends an episode (its `_isDone` is False), where Roboschool's
    # ends it at the first step whose alive bonus is -1 (a thigh or shin on the ground).
    by_rule = [f if f is not None else n for f, n in zip(first_failures, lengths)]
    print(json.dumps({
        "env": spec["env"],
        "episodes": args.episodes,
        "mean_return": float(np.mean(returns)),
        "std_return": float(np.std(returns)),
        "mean_distance": float(np.mean(distances)),
        "failures": failures,
        "mean_length": float(np.mean(lengths)),
        "mean_reward_terms": dict(zip(TERM_NAMES, (terms / args.episodes).tolist())),
        "failures_by_roboschool_rule": sum(1 for f in first_failures if f is not None),
        "mean_length_by_roboschool_rule": float(np.mean(by_rule)),
        "mean_return_by_roboschool_rules": float(np.mean(roboschool_returns)),
    }, indent=2))


if __name__ == "__main__":
    main()
