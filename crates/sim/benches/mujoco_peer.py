"""MuJoCo as a peer for the rapier simulation: the same Mico (URDF inertials and collision
primitives, servo gains, table and can), stepped at 1 kHz, steps per second of wall and CPU
time. Run it in the same session as the criterion bench and compare (docs/perf/sim.md):

    python3 -m venv /tmp/mjvenv && /tmp/mjvenv/bin/pip install mujoco
    cargo run --release -p tg-sim --example diag_realtime -- --episodes 1 --batch 0 --scene /tmp/scene.json
    /tmp/mjvenv/bin/python crates/sim/benches/mujoco_peer.py /tmp/scene.json

The MJCF is generated here from crates/kinematics/data/mico/m1n6s200.sim.urdf (nothing is committed but this
script). Settings: timestep 1 ms, implicitfast integrator, Newton solver (MuJoCo's defaults
otherwise), position actuators with the sim's default gains and the URDF effort limits.
"""

import json
import math
import os
import sys
import time
import xml.etree.ElementTree as ET

import mujoco
import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
URDF = os.path.join(HERE, "..", "..", "kinematics", "data", "mico", "m1n6s200.sim.urdf")
ARM_KP = [3000, 3000, 2000, 500, 500, 500]
ARM_KD = [80, 80, 36, 2, 5, 1]


def rpy_to_quat(r, p, y):
    """URDF fixed-axis roll-pitch-yaw (R = Rz Ry Rx) as a MuJoCo quaternion (w x y z)."""
    cr, sr = math.cos(r / 2), math.sin(r / 2)
    cp, sp = math.cos(p / 2), math.sin(p / 2)
    cy, sy = math.cos(y / 2), math.sin(y / 2)
    return (
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    )


def fmt(v):
    return " ".join(f"{x:.9g}" for x in v)


def origin(el):
    o = el.find("origin")
    xyz = [float(v) for v in (o.get("xyz", "0 0 0") if o is not None else "0 0 0").split()]
    rpy = [float(v) for v in (o.get("rpy", "0 0 0") if o is not None else "0 0 0").split()]
    return xyz, rpy


def geoms(link):
    out = []
    for c in link.findall("collision"):
        xyz, rpy = origin(c)
        g = c.find("geometry")[0]
        attrs = f'pos="{fmt(xyz)}" quat="{fmt(rpy_to_quat(*rpy))}" contype="1" conaffinity="0"'
        if g.tag == "cylinder":
            size = f'{g.get("radius")} {float(g.get("length")) / 2}'
        elif g.tag == "capsule":
            size = f'{g.get("radius")} {float(g.get("length")) / 2}'
        elif g.tag == "box":
            size = fmt([float(v) / 2 for v in g.get("size").split()])
        else:
            continue
        out.append(f'<geom type="{g.tag}" size="{size}" {attrs} friction="0.9"/>')
    return out


def inertial(link):
    i = link.find("inertial")
    if i is None:
        return ""
    xyz, _ = origin(i)
    m = i.find("mass").get("value")
    t = i.find("inertia")
    diag = [t.get("ixx"), t.get("iyy"), t.get("izz")]
    return f'<inertial pos="{fmt(xyz)}" mass="{m}" diaginertia="{" ".join(diag)}"/>'


def mjcf(scene):
    robot = ET.parse(URDF).getroot()
    links = {l.get("name"): l for l in robot.findall("link")}
    children = {}
    for j in robot.findall("joint"):
        children.setdefault(j.find("parent").get("link"), []).append(j)
    actuators = []

    def body(link_name, depth):
        link = links[link_name]
        parts = [inertial(link)] + geoms(link)
        for j in children.get(link_name, []):
            child = j.find("child").get("link")
            xyz, rpy = origin(j)
            kind = j.get("type")
            inner = []
            if kind in ("revolute", "continuous"):
                axis = j.find("axis").get("xyz")
                lim = j.find("limit")
                rng = ""
                if kind == "revolute":
                    rng = f'range="{lim.get("lower")} {lim.get("upper")}" limited="true"'
                name = j.get("name")
                finger = "finger" in name
                arm = "joint_" in name and not finger
                armature = 'armature="1e-4"' if finger else ""
                inner.append(f'<joint name="{name}" axis="{axis}" {rng} damping="0" {armature}/>')
                if arm:
                    k = int(name[-1]) - 1
                    eff = float(lim.get("effort"))
                    actuators.append(
                        f'<position joint="{name}" kp="{ARM_KP[k]}" kv="{ARM_KD[k]}" '
                        f'forcerange="{-eff} {eff}" forcelimited="true"/>'
                    )
                else:
                    actuators.append(
                        f'<position name="{name}_act" joint="{name}" kp="20" kv="0.1" '
                        f'forcerange="-0.5 0.5" forcelimited="true"/>'
                    )
            if links[child].find("inertial") is None and not links[child].findall("collision"):
                continue  # massless frames (the tool frame)
            parts.append(
                f'<body name="{child}" pos="{fmt(xyz)}" quat="{fmt(rpy_to_quat(*rpy))}">'
                + "".join(inner)
                + body(child, depth + 1)
                + "</body>"
            )
        return "".join(parts)

    arm = body("m1n6s200_link_base", 0)
    can = ""
    if scene is not None:
        x, y, z = scene["object"]
        r, h, m = scene["radius"], scene["height"], scene["mass"]
        can = (
            f'<body name="can" pos="{x} {y} {z + h / 2}"><freejoint/>'
            f'<geom type="cylinder" size="{r} {h / 2}" mass="{m}" contype="2" conaffinity="5" '
            f'friction="1 0.005 0.0001"/></body>'
        )
    return f"""<mujoco model="mico">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.001" gravity="0 0 -9.81" integrator="implicitfast"/>
  <worldbody>
    <geom name="table" type="box" size="0.8 0.8 0.025" pos="0.3 0 -0.025" contype="4" conaffinity="3"
          friction="0.5"/>
    <body name="m1n6s200_link_base">{arm}</body>
    {can}
  </worldbody>
  <actuator>{"".join(actuators)}</actuator>
</mujoco>"""


def rate(model, data, steps):
    wall, cpu = time.perf_counter(), time.process_time()
    mujoco.mj_step(model, data, nstep=steps)
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    return steps / wall, steps / cpu


def main():
    scene = json.load(open(sys.argv[1])) if len(sys.argv) > 1 else None
    q = scene["q"] if scene else [1.415, 1.564, 4.263, 0.859, 1.818, 2.134]
    model = mujoco.MjModel.from_xml_string(mjcf(scene))
    data = mujoco.MjData(model)
    arm_joints = [model.joint(f"m1n6s200_joint_{i}").qposadr[0] for i in range(1, 7)]
    for i, adr in enumerate(arm_joints):
        data.qpos[adr] = q[i]
    data.ctrl[:6] = q
    mujoco.mj_forward(model, data)
    print(f"MuJoCo {mujoco.__version__}: nq {model.nq}, nv {model.nv}, {model.ngeom} geoms, "
          f"{model.nu} actuators; timestep {model.opt.timestep}, integrator implicitfast, "
          f"solver {['PGS', 'CG', 'Newton'][model.opt.solver]}")
    mujoco.mj_step(model, data, nstep=500)
    free = [rate(model, data, 20000) for _ in range(3)]
    print("hold, no contact:      median {:.0f} steps/s wall, {:.0f} steps/s CPU (contacts: {})".format(
        np.median([f[0] for f in free]), np.median([f[1] for f in free]), data.ncon))
    if scene is not None:
        # Move the can into the hand (palm gap 5 mm) and close both fingers on it.
        hand = model.body("m1n6s200_link_6").id
        palm_axis = -data.xmat[hand].reshape(3, 3)[:, 2]  # link 6 -z = hand z
        can_adr = model.body("can").jntadr[0]
        qadr = model.jnt_qposadr[can_adr]
        offset = (scene["gap"] - 0.005) * palm_axis
        data.qpos[qadr:qadr + 2] -= offset[:2]
        for name in ("m1n6s200_joint_finger_1", "m1n6s200_joint_finger_2"):
            data.ctrl[model.actuator(f"{name}_act").id] = 1.2
        mujoco.mj_step(model, data, nstep=3000)
        held = [rate(model, data, 20000) for _ in range(3)]
        print("fingers closed on can: median {:.0f} steps/s wall, {:.0f} steps/s CPU (contacts: {})".format(
            np.median([h[0] for h in held]), np.median([h[1] for h in held]), data.ncon))
        fingers = [data.qpos[model.joint(n).qposadr[0]] for n in ("m1n6s200_joint_finger_1", "m1n6s200_joint_finger_2")]
        drift = max(abs(data.qpos[a] - q[i]) for i, a in enumerate(arm_joints))
        pairs = sorted({(model.geom(c.geom1).bodyid[0], model.geom(c.geom2).bodyid[0]) for c in data.contact[:data.ncon]})
        names = [(model.body(a).name, model.body(b).name) for a, b in pairs]
        print(f"  sanity: finger angles {fingers[0]:.2f} {fingers[1]:.2f} rad, arm joint error {drift * 1e3:.1f} mrad, contact pairs {names}")


if __name__ == "__main__":
    main()
