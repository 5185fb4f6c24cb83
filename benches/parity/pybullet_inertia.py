"""Writes a coachnet robot file (TOML) with each body's principal moments of inertia as PyBullet
reports them (`getDynamicsInfo`), for the parity bench's inertia setting.

    python pybullet_inertia.py --env hopper --robot assets/robots/hopper.toml --out robot.toml

Every body of the robot file must be a PyBullet part of the same name, with its inertial frame
along the world axes at the nominal pose (as the capsules of Roboschool's walkers have it);
otherwise the moments would be about other axes than the file's `inertia` means, and the
script stops. Each body's `name = "..."` line gains an `inertia = [Ixx, Iyy, Izz]` line.
Needs pybullet and gym 0.26 (`bash benches/parity/install.sh`).
"""

import argparse
import os
import re
import sys

# The PyBullet environments are benches/zoo/pybullet_eval.py's.
sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "zoo"))
from pybullet_eval import ENVS  # noqa: E402


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", required=True, choices=sorted(ENVS))
    parser.add_argument("--robot", required=True, help="the robot file to add the moments to")
    parser.add_argument("--out", required=True)
    args = parser.parse_args()
    env = ENVS[args.env]()
    env.reset()
    moments = {}
    for name, part in env.robot.parts.items():
        info = env._p.getDynamicsInfo(part.bodies[part.bodyIndex], part.bodyPartIndex)
        moments[name] = (info[2], info[4])
    text = open(args.robot).read()
    out, bodies = [], 0
    for line in text.splitlines(keepends=True):
        out.append(line)
        match = re.fullmatch(r'name = "([^"]+)"\n', line)
        if match and out[-2].strip() == "[[bodies]]":
            name = match.group(1)
            if name not in moments:
                sys.exit(f"body `{name}` is not a part of PyBullet's {args.env}")
            inertia, orientation = moments[name]
            if max(abs(a - b) for a, b in zip(orientation, (0, 0, 0, 1))) > 1e-6:
                sys.exit(f"PyBullet's `{name}` has its inertial frame turned by {orientation}")
            out.append("inertia = [%s]\n" % ", ".join(f"{i:.6g}" for i in inertia))
            bodies += 1
    if bodies == 0:
        sys.exit(f"{args.robot} has no [[bodies]] with a name line")
    with open(args.out, "w") as f:
        f.write("".join(out))


if __name__ == "__main__":
    main()
