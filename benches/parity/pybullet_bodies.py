"""Each link of an MJCF robot file as PyBullet's loadMJCF builds it: mass (kg), principal
moments of inertia (kg m^2, along the link's axes) and centre of mass (world, m, at the pose the
file gives), from getDynamicsInfo and getLinkState. The MJCF importer's PyBullet reading
(`env.mjcf_reading = "pybullet"`) is tested against this script's output.

    python benches/parity/pybullet_bodies.py assets/robots/reference/pybullet/hopper.xml ...
"""
import json
import sys

import pybullet as p


def bodies(path):
    client = p.connect(p.DIRECT)
    try:
        out = {}
        for body in p.loadMJCF(path, physicsClientId=client):
            for link in range(p.getNumJoints(body, physicsClientId=client)):
                mass, _, inertia = p.getDynamicsInfo(body, link, physicsClientId=client)[:3]
                if mass == 0.0:
                    continue  # the importer's massless links between a body and its joints
                name = p.getJointInfo(body, link, physicsClientId=client)[12].decode()
                centre = p.getLinkState(body, link, computeForwardKinematics=True,
                                        physicsClientId=client)[0]
                out[name] = {"mass": mass, "inertia": list(inertia), "center_of_mass": list(centre)}
        return out
    finally:
        p.disconnect(client)


if __name__ == "__main__":
    print(json.dumps({path: bodies(path) for path in sys.argv[1:]}, indent=1))
