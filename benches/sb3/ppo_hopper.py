"""Stable-Baselines3's PPO on Gymnasium's MuJoCo Hopper, timed: the reference side of
`cargo bench --bench versus_sb3`.

PPO at SB3's defaults (which are Schulman et al. 2017's MuJoCo settings: one environment, 2,048
steps per update, 10 epochs, minibatch 64), on the CPU with one torch thread. Prints one JSON
object: the timesteps trained, the wall seconds of `learn`, their ratio, and the versions used.
"""

import argparse
import json
import tempfile
import time

import torch

torch.set_num_threads(1)

import gymnasium as gym  # noqa: E402
import mujoco  # noqa: E402
import stable_baselines3  # noqa: E402
from stable_baselines3 import PPO  # noqa: E402
from stable_baselines3.common.logger import configure  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--timesteps", type=int, default=20480)
    parser.add_argument("--env", default="Hopper-v5")
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args()
    model = PPO("MlpPolicy", args.env, device="cpu", seed=args.seed, verbose=0)
    with tempfile.TemporaryDirectory() as logs:
        # SB3's default logger leaves a folder in the temporary directory per run.
        model.set_logger(configure(logs, []))
        started = time.perf_counter()
        model.learn(total_timesteps=args.timesteps)
        seconds = time.perf_counter() - started
    steps = model.num_timesteps
    print(
        json.dumps(
            {
                "env": args.env,
                "timesteps": steps,
                "seconds": seconds,
                "timesteps_per_second": steps / seconds,
                "torch_threads": torch.get_num_threads(),
                "versions": {
                    "stable_baselines3": stable_baselines3.__version__,
                    "torch": torch.__version__,
                    "gymnasium": gym.__version__,
                    "mujoco": mujoco.__version__,
                },
            }
        )
    )


if __name__ == "__main__":
    main()
