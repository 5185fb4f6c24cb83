"""What PyBullet does with an MJCF file's joints, with gravity off and the default motors off:
whether a joint's `stiffness` pulls it back (a joint set 0.3 rad off its spring's rest, then
200 steps of 1/240 s), and what slows a joint set turning (from 1, 2 and 4 rad/s) with and
without Bullet's link damping (`changeDynamics(linearDamping, angularDamping)`, 0.04 unless
changed). Prints JSON.

    python benches/parity/pybullet_joint_probes.py benches/parity/probes/compound-inertial.xml \
      benches/parity/probes/damping.xml
"""
import json
import sys

import pybullet as p


def loaded(path, damping=None):
    client = p.connect(p.DIRECT)
    body = p.loadMJCF(path, physicsClientId=client)[0]
    p.setGravity(0, 0, 0, physicsClientId=client)
    for j in range(p.getNumJoints(body, physicsClientId=client)):
        p.setJointMotorControl2(body, j, p.VELOCITY_CONTROL, force=0, physicsClientId=client)
    if damping is not None:
        for j in range(-1, p.getNumJoints(body, physicsClientId=client)):
            p.changeDynamics(body, j, linearDamping=damping, angularDamping=damping,
                             physicsClientId=client)
    return client, body


def spring(path):
    client, body = loaded(path)
    p.resetJointState(body, 0, 0.3, physicsClientId=client)
    for _ in range(200):
        p.stepSimulation(physicsClientId=client)
    angle = p.getJointState(body, 0, physicsClientId=client)[0]
    p.disconnect(client)
    return {"joint stiffness 100 in the file; angle after 200 steps from 0.3 rad": angle}


def decay(path):
    out = {}
    for damping in [None, 0.0]:
        client, body = loaded(path, damping)
        row = {}
        for speed in [1.0, 2.0, 4.0]:
            p.resetJointState(body, 0, 0.0, targetVelocity=speed, physicsClientId=client)
            for _ in range(240):
                p.stepSimulation(physicsClientId=client)
            row[f"from {speed} rad/s, after 1 s"] = p.getJointState(body, 0,
                                                                    physicsClientId=client)[1]
        out["link damping " + ("as loaded" if damping is None else str(damping))] = row
        p.disconnect(client)
    return out


if __name__ == "__main__":
    print(json.dumps({"spring": spring(sys.argv[1]), "decay": decay(sys.argv[2])}, indent=1))
