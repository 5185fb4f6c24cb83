"""Replays a coachnet step trace's actions open loop in PyBullet's locomotion environments,
from the trace's own initial state, and writes PyBullet's steps as a step trace of the same
format, so that `divergence.py` can set the two simulators' trajectories side by side.

    python pybullet_replay.py --env hopper --trace here.jsonl --out pybullet.jsonl
    python pybullet_replay.py --env hopper --trace here.jsonl --policy policy.json --out pybullet.jsonl

The initial state is read from each seed's first observation in the trace: every joint's
position from its relative position (Roboschool's `2 (q - mid) / (hi - lo)`, with PyBullet's
own joint limits), every velocity zero, and the torso at the model's nominal pose, which is
the reset of coachnet's locomotion tasks with no scenario family on (the paper's). A trace
whose first observation has a joint velocity, or a torso off its nominal pose, is refused:
that initial state is not one PyBullet's reset can be told. Each seed's recorded actions are
then applied in order (torque = power x gear x clip(a, -1, 1), as both simulators do), for
as long as the recording lasts, whatever PyBullet's own rules say of the episode's end. With
`--policy` (a coachnet policy file, `benches/zoo/pybullet_eval.py`'s input), the policy acts
closed loop instead (its mean action, as `coachnet eval` acts) for as many steps as the
recording has, from the same initial state: the same policy in both simulators, from one state.

A line is {"seed", "step", "observation", "action", "reward", "end"}: the observation the
action was applied on, and `end` "Terminated" where PyBullet's rules end the episode (the
alive bonus below zero), otherwise null. Needs numpy, pybullet and gym 0.26 (for
pybullet_envs): `bash benches/parity/install.sh`.
"""

import argparse
import json
import os
import sys
from collections import defaultdict

import numpy as np

# The PyBullet environments and the policy reader are benches/zoo/pybullet_eval.py's.
sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "zoo"))
from pybullet_eval import ENVS, Policy  # noqa: E402

# Observation layout of Roboschool's walkers: 8 torso entries, then (relative position,
# 0.1 x velocity) per joint, then the feet's contact flags.
TORSO = 8


def read_trace(path):
    steps = defaultdict(list)
    with open(path) as f:
        for number, line in enumerate(f, 1):
            if not line.strip():
                continue
            row = json.loads(line)
            seed, step = row["seed"], row["step"]
            if step != len(steps[seed]):
                sys.exit(f"{path} line {number}: seed {seed} at step {step} where step "
                         f"{len(steps[seed])} comes next")
            steps[seed].append(row)
    if not steps:
        sys.exit(f"{path}: no steps")
    return steps


def initial_positions(env, observation, seed):
    joints = env.robot.ordered_joints
    obs = np.asarray(observation, dtype=np.float64)
    expected = TORSO + 2 * len(joints) + len(env.robot.foot_list)
    if len(obs) < expected:
        sys.exit(f"seed {seed}: an observation of {len(obs)} entries, where PyBullet's "
                 f"{type(env).__name__} has {expected}; is this trace of another robot?")
    torso, pairs = obs[:TORSO], obs[TORSO:TORSO + 2 * len(joints)]
    if np.any(np.abs(torso[[0, 3, 4, 5, 6, 7]]) > 1e-5) or np.any(np.abs(pairs[1::2]) > 1e-5):
        sys.exit(f"seed {seed}: the first observation has the torso off its nominal pose or a "
                 "joint moving; replay a trace of a config with no scenario family on")
    positions = []
    for joint, relative in zip(joints, pairs[0::2]):
        mid = 0.5 * (joint.lowerLimit + joint.upperLimit)
        positions.append(mid + 0.5 * relative * (joint.upperLimit - joint.lowerLimit))
    return positions


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", required=True, choices=sorted(ENVS))
    parser.add_argument("--trace", required=True, help="a coachnet step trace (open-loop's)")
    parser.add_argument("--out", required=True)
    parser.add_argument("--policy", help="act with this policy file closed loop instead")
    args = parser.parse_args()
    recorded = read_trace(args.trace)
    policy = None
    if args.policy:
        with open(args.policy) as f:
            policy = Policy(json.load(f))
    env = ENVS[args.env]()
    with open(args.out, "w") as out:
        for seed in sorted(recorded):
            env.seed(0)
            env.reset()
            for joint, q in zip(env.robot.ordered_joints, initial_positions(env, recorded[seed][0]["observation"], seed)):
                joint.reset_current_position(q, 0.0)
            env.robot.initial_z = None
            obs = env.robot.calc_state()
            env.potential = env.robot.calc_potential()
            ended = False
            for row in recorded[seed]:
                if policy is None:
                    action = np.asarray(row["action"], dtype=np.float64)
                else:
                    action = policy.act(obs, row["step"])
                next_obs, reward, done, _ = env.step(action)
                end = "Terminated" if done and not ended else None
                ended = ended or done
                out.write(json.dumps({
                    "seed": seed,
                    "step": row["step"],
                    "observation": [float(x) for x in obs],
                    "action": [float(a) for a in action],
                    "reward": float(reward),
                    "end": end,
                }) + "\n")
                obs = next_obs


if __name__ == "__main__":
    main()
