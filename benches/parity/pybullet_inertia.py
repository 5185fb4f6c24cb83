"""Writes a coachnet robot file (TOML) with each body's principal moments of inertia as PyBullet
reports them (`getDynamicsInfo`), for the parity bench's inertia setting; with `--mass`, each
body's mass and centre of mass too (at the nominal pose, every joint at 0), and with `--ranges`
each joint's range (`getJointInfo`'s limits).

    python pybullet_inertia.py --env hopper --robot assets/robots/hopper.toml --out robot.toml

Every body of the robot file must be a PyBullet part of the same name, with its inertial frame
along the world axes at the nominal pose (as the capsules of Roboschool's walkers have it);
otherwise the moments would be about other axes than the file's `inertia` means, and the
script stops. Each body's `name = "..."` line gains an `inertia = [Ixx, Iyy, Izz]` line (and
`mass`, `center_of_mass` lines with `--mass`); each joint's `range` line is PyBullet's with
`--ranges`.
Needs pybullet and gym 0.26 (`bash benches/parity/install.sh`).
"""

import argparse
import math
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
    parser.add_argument("--mass", action="store_true", help="write masses and centres of mass too")
    parser.add_argument("--ranges", action="store_true", help="write PyBullet's joint ranges")
    args = parser.parse_args()
    env = ENVS[args.env]()
    env.reset()
    p = env._p
    # The nominal pose: every joint of every body at 0, at rest.
    for body in {part.bodies[part.bodyIndex] for part in env.robot.parts.values()}:
        for j in range(p.getNumJoints(body)):
            p.resetJointState(body, j, 0.0, 0.0)
    moments = {}
    for name, part in env.robot.parts.items():
        body, link = part.bodies[part.bodyIndex], part.bodyPartIndex
        info = p.getDynamicsInfo(body, link)
        center = p.getLinkState(body, link, computeForwardKinematics=1)[0] if link >= 0 else None
        moments[name] = (info[2], info[4], info[0], center)
    ranges = {}
    for name, joint in env.robot.jdict.items():
        info = p.getJointInfo(joint.bodies[joint.bodyIndex], joint.jointIndex)
        ranges[name] = (math.degrees(info[8]), math.degrees(info[9]))
    text = open(args.robot).read()
    out, bodies, section = [], 0, None
    for line in text.splitlines(keepends=True):
        if line.startswith("[["):
            section = line.strip()
        if args.ranges and section == "[[joints]]" and line.startswith("range = "):
            joint = next(l for l in reversed(out) if l.startswith("name = "))
            name = re.fullmatch(r'name = "([^"]+)"\n', joint).group(1)
            if name not in ranges:
                sys.exit(f"joint `{name}` is not a joint of PyBullet's {args.env}")
            line = "range = [%.4f, %.4f]\n" % ranges[name]
        out.append(line)
        match = re.fullmatch(r'name = "([^"]+)"\n', line)
        if match and out[-2].strip() == "[[bodies]]":
            name = match.group(1)
            if name not in moments:
                sys.exit(f"body `{name}` is not a part of PyBullet's {args.env}")
            inertia, orientation, mass, center = moments[name]
            if max(abs(a - b) for a, b in zip(orientation, (0, 0, 0, 1))) > 1e-6:
                sys.exit(f"PyBullet's `{name}` has its inertial frame turned by {orientation}")
            out.append("inertia = [%s]\n" % ", ".join(f"{i:.6g}" for i in inertia))
            if args.mass:
                if center is None:
                    sys.exit(f"PyBullet's `{name}` is a base, with no link state")
                out.append(f"mass = {mass:.6g}\n")
                out.append("center_of_mass = [%s]\n" % ", ".join(f"{c:.6g}" for c in center))
            bodies += 1
    if bodies == 0:
        sys.exit(f"{args.robot} has no [[bodies]] with a name line")
    with open(args.out, "w") as f:
        f.write("".join(out))


if __name__ == "__main__":
    main()
