"""Writes a Stable-Baselines3 PPO/A2C MlpPolicy as a coachnet policy file (JSON).

    python export_sb3.py --model M.zip [--vecnormalize vecnormalize.pkl] [--time-feature]
                         --env walker2d --out policy.json

The actor is `mlp_extractor.policy_net` (Linear/activation pairs) followed by `action_net`, in
PyTorch's `[d_out][d_in]` layout; with gSDE the deterministic action is that mean too. The
observation statistics are VecNormalize's `obs_rms` (mean, var, count) with its `clip_obs`;
unknown classes in the pickle (old `gym` spaces, say) are read as plain objects, so neither gym
nor the environment has to be installed. `--time-feature` says that the model was trained
behind sb3_contrib's TimeFeatureWrapper (rl-baselines3-zoo's `env_wrapper`), so its input ends
with `1 - t / max_steps`.

Needs torch (benches/sb3/install.sh installs it).
"""

import argparse
import io
import json
import pickle
import zipfile

import torch


class _Stub:
    """Stands in for any class the pickle names that is not needed here."""

    def __init__(self, *args, **kwargs):
        pass

    def __setstate__(self, state):
        if isinstance(state, dict):
            self.__dict__.update(state)


class _Unpickler(pickle.Unpickler):
    def find_class(self, module, name):
        if module.startswith("numpy"):
            return super().find_class(module, name)
        if module in ("builtins", "collections", "copyreg", "_codecs"):
            return super().find_class(module, name)
        return _Stub


def _actor_layers(state):
    layers = []
    index = 0
    while f"mlp_extractor.policy_net.{index}.weight" in state:
        layers.append(f"mlp_extractor.policy_net.{index}")
        index += 2  # Linear, activation, Linear, ...
    if not layers:
        raise SystemExit(f"no mlp_extractor.policy_net layers among {sorted(state)}")
    layers.append("action_net")
    return [
        {
            "weight": state[f"{name}.weight"].double().tolist(),
            "bias": state[f"{name}.bias"].double().tolist(),
        }
        for name in layers
    ]


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", required=True, help="the SB3 .zip")
    parser.add_argument("--vecnormalize", help="VecNormalize statistics (.pkl)")
    parser.add_argument("--time-feature", action="store_true")
    parser.add_argument("--activation", default="relu", choices=["relu", "tanh"])
    parser.add_argument("--env", required=True, help="coachnet environment name")
    parser.add_argument("--source", default=None, help="where the model came from")
    parser.add_argument("--out", required=True)
    args = parser.parse_args()

    with zipfile.ZipFile(args.model) as archive:
        state = torch.load(
            io.BytesIO(archive.read("policy.pth")), map_location="cpu", weights_only=True
        )
    policy = {
        "env": args.env,
        "activation": args.activation,
        "time_feature": args.time_feature,
        "actor": _actor_layers(state),
        "source": args.source or args.model,
    }
    if args.vecnormalize:
        with open(args.vecnormalize, "rb") as f:
            normalizer = _Unpickler(f).load()
        if getattr(normalizer, "norm_obs", True):
            rms = normalizer.obs_rms
            policy["observation_normalization"] = {
                "mean": [float(x) for x in rms.mean],
                "var": [float(x) for x in rms.var],
                "clip": float(normalizer.clip_obs),
                "count": float(rms.count),
            }
            epsilon = float(getattr(normalizer, "epsilon", 1e-8))
            if abs(epsilon - 1e-8) > 1e-12:
                raise SystemExit(f"VecNormalize epsilon {epsilon}; coachnet normalises with 1e-8")
    with open(args.out, "w") as f:
        json.dump(policy, f)
    shapes = [(len(layer["weight"][0]), len(layer["bias"])) for layer in policy["actor"]]
    print(f"wrote {args.out}: layers (in, out) {shapes}, normalised: {'observation_normalization' in policy}")


if __name__ == "__main__":
    main()
