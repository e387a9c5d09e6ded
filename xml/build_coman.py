#!/usr/bin/env python3
"""Generate the COMAN MJCF model and its four scenes (flat, uneven, tilt, rotate) from the IIT URDF.

    python xml/build_coman.py            # rewrites xml/coman.xml and xml/scene_*.xml
    python xml/build_coman.py --out DIR  # writes them into DIR instead (the test compares the two)

Inputs (all in ``xml/source/``, copied unmodified from the IIT COMAN URDF package, BSD-3-Clause, see
``xml/source/LICENSE_SOURCE.txt``):

* ``coman_no_xtion.urdf``: the IIT xacro output with forearms, wrists and SoftHands, without the Xtion staff.
  Its 29 revolute joints become the paper's 23 hinges: the three forearm/wrist joints per arm are welded
  (``FOREARM_JOINTS``) and their links' masses lumped rigidly into the elbow link, so the model keeps the
  31.46 kg of the real robot (the 23-joint URDF variant drops the forearms and weighs 28.9 kg).
* ``capsules.csv``: the upstream capsule fits of the simplified meshes, used for the visual-only look.

Everything the model card (``xml/README.md``) justifies — gains, limits, contact, solver — is a constant at
the top of this file, so that a change is made in one place and the XML is always regenerated from it.
"""

from __future__ import annotations

import argparse
import math
import pathlib
import xml.etree.ElementTree as ET

import numpy as np

HERE = pathlib.Path(__file__).resolve().parent
SOURCE = HERE / "source"
URDF = SOURCE / "coman_no_xtion.urdf"
CAPSULES = SOURCE / "capsules.csv"

# --- the 23 actuated joints, in the canonical order of kernel/joints.py (the body tree is emitted in it) ---
RIGHT_LEG = ("RHipSag", "RHipLat", "RHipYaw", "RKneeSag", "RAnkLat", "RAnkSag")
LEFT_LEG = ("LHipSag", "LHipLat", "LHipYaw", "LKneeSag", "LAnkLat", "LAnkSag")
WAIST = ("WaistLat", "WaistSag", "WaistYaw")
RIGHT_ARM = ("RShSag", "RShLat", "RShYaw", "RElbj")
LEFT_ARM = ("LShSag", "LShLat", "LShYaw", "LElbj")
JOINTS = RIGHT_LEG + LEFT_LEG + WAIST + RIGHT_ARM + LEFT_ARM
FOREARM_JOINTS = ("LForearmPlate", "LWrj1", "LWrj2", "RForearmPlate", "RWrj1", "RWrj2")  # welded

# --- simulation options (model card, "Solver") ---
TIMESTEP = 0.0025  # [s]; 2 substeps per 5 ms control period
ITERATIONS = 4
LS_ITERATIONS = 8

# --- actuators (model card, "Actuators"): position servos, kp [N m/rad], kv [N m s/rad] ---
GAINS = {"leg": (300.0, 6.0), "waist": (300.0, 6.0), "arm": (100.0, 2.0)}
TORQUE_LIMIT = 50.0  # [N m], the URDF's (marked "fake") effort limit
ARMATURE = {"leg": 0.02, "waist": 0.02, "arm": 0.01}  # [kg m^2] reflected motor inertia
DAMPING = 1.0  # [N m s/rad] passive joint damping (the URDF's 3.0 is taken up by the actuators' kv)
FRICTION = "1.0 0.02 0.001"

# --- geometry ---
FOOT_HALF = (0.10, 0.05, 0.02)  # [m] sole box 0.20 x 0.10 x 0.04 (URDF collision box)
FOOT_POS = (0.03, 0.0, -0.07)  # [m] box centre in the foot (ankle) frame
SHIN_RADIUS = 0.035  # [m] slim shank capsule, only for leg-crossing contacts
# On the heightfield the soles collide through 6 small spheres each (corners and mid-edges of the sole, bottoms on
# the sole plane): MJX's hfield-sphere test is about 5x cheaper than its hfield-box (convex) test (the uneven
# scene's throughput with either: docs/benchmarks.md, "Raw MJX physics").
SOLE_SPHERE_RADIUS = 0.01  # [m]
SOLE_SPHERE_XY = ((0.12, 0.04), (0.12, -0.04), (0.03, 0.04), (0.03, -0.04), (-0.06, 0.04), (-0.06, -0.04))

# Torso and pelvis shells look better as their mesh bounding boxes (min/max corners of the IIT meshes in the link
# frame) than as the upstream capsules; the torso box top sets the robot's standing height.
SHELL_BOXES = {
    "DWYTorso": ((-0.1387, -0.1108, -0.01378), (0.07116, 0.1108, 0.2401)),
    "Waist": ((-0.1039, -0.06298, -0.0516), (0.053, 0.06295, 0.1507)),
}

# The capsule fits enclose the meshes generously; the open SoftHands and wrist motors look better much slimmer.
VISUAL_SHRINK = {"LSoftHand": 0.45, "RSoftHand": 0.45, "LForearm": 0.65, "RForearm": 0.65}

# --- named frames kept as sites: URDF link -> site name ---
SITES = {
    "r_sole": "r_sole",
    "l_sole": "l_sole",
    "r_toe": "r_toe",
    "l_toe": "l_toe",
    "imu_link": "imu",
    "torso": "torso",
    "r_wrist": "r_wrist",
    "l_wrist": "l_wrist",
    "LSoftHand": "l_hand",
    "RSoftHand": "r_hand",
}

# Walking crouch of the kernel, used as the "home" keyframe (the paper author's public COMAN code, GitHub
# MohammadKasaei/HumanoidWalking: hip-to-ankle height 0.365 m).
THIGH, SHANK, ANKLE_TO_SOLE = 0.2258, 0.2010, 0.090
HIP_TO_ANKLE = 0.365


def rpy_to_mat(rpy) -> np.ndarray:
    """URDF fixed-axis roll-pitch-yaw: R = Rz(yaw) Ry(pitch) Rx(roll)."""
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return rz @ ry @ rx


def mat_to_quat(m: np.ndarray) -> np.ndarray:
    """Rotation matrix -> unit quaternion (w, x, y, z), w >= 0."""
    w = math.sqrt(max(0.0, 1.0 + m[0, 0] + m[1, 1] + m[2, 2])) / 2
    x = math.sqrt(max(0.0, 1.0 + m[0, 0] - m[1, 1] - m[2, 2])) / 2
    y = math.sqrt(max(0.0, 1.0 - m[0, 0] + m[1, 1] - m[2, 2])) / 2
    z = math.sqrt(max(0.0, 1.0 - m[0, 0] - m[1, 1] + m[2, 2])) / 2
    x = math.copysign(x, m[2, 1] - m[1, 2])
    y = math.copysign(y, m[0, 2] - m[2, 0])
    z = math.copysign(z, m[1, 0] - m[0, 1])
    q = np.array([w, x, y, z])
    return q / np.linalg.norm(q)


def fmt(v, digits: int = 6) -> str:
    return " ".join(f"{float(x):.{digits}g}" if abs(float(x)) > 1e-12 else "0" for x in np.atleast_1d(v))


class Urdf:
    """The parts of a URDF this generator needs: links' inertials, joints' frames, axes and limits."""

    def __init__(self, path: pathlib.Path):
        root = ET.parse(path).getroot()
        self.inertial: dict[str, tuple[float, np.ndarray, np.ndarray]] = {}
        for link in root.findall("link"):
            inertial = link.find("inertial")
            if inertial is None:
                continue
            origin = inertial.find("origin")
            com = (
                np.array([float(v) for v in origin.get("xyz", "0 0 0").split()]) if origin is not None else np.zeros(3)
            )
            assert origin is None or all(abs(float(v)) < 1e-12 for v in origin.get("rpy", "0 0 0").split())
            i = inertial.find("inertia").attrib
            inertia = np.array(
                [
                    [float(i["ixx"]), float(i["ixy"]), float(i["ixz"])],
                    [float(i["ixy"]), float(i["iyy"]), float(i["iyz"])],
                    [float(i["ixz"]), float(i["iyz"]), float(i["izz"])],
                ]
            )
            self.inertial[link.get("name")] = (float(inertial.find("mass").get("value")), com, inertia)
        self.children: dict[str, list[dict]] = {}
        for joint in root.findall("joint"):
            if joint.get("type") == "floating":
                continue
            origin = joint.find("origin")
            xyz = np.array([float(v) for v in origin.get("xyz").split()]) if origin is not None else np.zeros(3)
            rpy = np.array([float(v) for v in origin.get("rpy").split()]) if origin is not None else np.zeros(3)
            limit = joint.find("limit")
            axis = joint.find("axis")
            self.children.setdefault(joint.find("parent").get("link"), []).append(
                {
                    "name": joint.get("name"),
                    "type": joint.get("type"),
                    "child": joint.find("child").get("link"),
                    "pos": xyz,
                    "rot": rpy_to_mat(rpy),
                    "axis": np.array([float(v) for v in axis.get("xyz").split()]) if axis is not None else None,
                    "range": (float(limit.get("lower")), float(limit.get("upper"))) if limit is not None else None,
                }
            )


def load_capsules() -> dict[str, tuple[np.ndarray, np.ndarray, float, float]]:
    caps = {}
    for line in CAPSULES.read_text().splitlines():
        if line.startswith("#") or not line.strip():
            continue
        name, *vals = line.split(",")
        v = [float(x) for x in vals]
        caps[name] = (np.array(v[0:3]), rpy_to_mat(v[3:6]), v[6], v[7])
    return caps


def joint_group(name: str) -> str:
    if name in WAIST:
        return "waist"
    return "arm" if name in RIGHT_ARM + LEFT_ARM else "leg"


def fuse(urdf: Urdf, link: str, pos: np.ndarray, rot: np.ndarray, parts: list, sites: list) -> list[dict]:
    """Collect ``link`` and every link welded to it (fixed joints, welded forearm joints) into one body.

    Returns the actuated child joints that start new bodies, with their frames relative to the body.
    """
    parts.append((link, pos, rot))
    if link in SITES:
        sites.append((SITES[link], pos, rot))
    new_bodies = []
    for j in urdf.children.get(link, []):
        cpos, crot = pos + rot @ j["pos"], rot @ j["rot"]
        if j["type"] == "revolute" and j["name"] in JOINTS:
            new_bodies.append({**j, "pos": cpos, "rot": crot})
        else:  # fixed, or a welded forearm/wrist joint at q = 0
            assert j["type"] == "fixed" or j["name"] in FOREARM_JOINTS, j["name"]
            new_bodies += fuse(urdf, j["child"], cpos, crot, parts, sites)
    return new_bodies


def lumped_inertial(urdf: Urdf, parts: list) -> tuple[float, np.ndarray, np.ndarray]:
    """Mass, COM and inertia about the COM (body frame) of rigidly joined links (parallel-axis theorem)."""
    items = [
        (urdf.inertial[n][0], p + r @ urdf.inertial[n][1], r @ urdf.inertial[n][2] @ r.T)
        for n, p, r in parts
        if n in urdf.inertial
    ]
    mass = sum(m for m, _, _ in items)
    com = sum(m * c for m, c, _ in items) / mass
    inertia = np.zeros((3, 3))
    for m, c, i in items:
        d = c - com
        inertia += i + m * (d @ d * np.eye(3) - np.outer(d, d))
    return mass, com, inertia


def emit_body(urdf: Urdf, caps: dict, parent: ET.Element, link: str, joint: dict | None) -> None:
    body = ET.SubElement(parent, "body", name=link)
    if joint is not None:
        body.set("pos", fmt(joint["pos"]))
        if not np.allclose(joint["rot"], np.eye(3)):
            body.set("quat", fmt(mat_to_quat(joint["rot"])))
    else:
        body.set("pos", f"0 0 {HIP_TO_ANKLE + ANKLE_TO_SOLE:.4f}")
        body.set("childclass", "coman")
        ET.SubElement(body, "freejoint", name="root")
    parts, sites = [], []
    children = fuse(urdf, link, np.zeros(3), np.eye(3), parts, sites)
    mass, com, inertia = lumped_inertial(urdf, parts)
    ET.SubElement(
        body,
        "inertial",
        pos=fmt(com),
        mass=f"{mass:.6g}",
        fullinertia=fmt([inertia[0, 0], inertia[1, 1], inertia[2, 2], inertia[0, 1], inertia[0, 2], inertia[1, 2]]),
    )
    if joint is not None:
        group = joint_group(joint["name"])
        ET.SubElement(
            body,
            "joint",
            name=joint["name"],
            axis=fmt(joint["axis"]),
            range=fmt(joint["range"]),
            armature=f"{ARMATURE[group]}",
        )
    for name, p, r in parts:  # visual-only capsules of every fused link
        if name in SHELL_BOXES:
            lo, hi = (np.array(v) for v in SHELL_BOXES[name])
            ET.SubElement(
                body,
                "geom",
                name=f"{name}_visual",
                type="box",
                pos=fmt(p + r @ ((lo + hi) / 2)),
                size=fmt((hi - lo) / 2),
                **{"class": "visual"},
            )
            continue
        if name not in caps:
            continue
        c, cr, radius, length = caps[name]
        ET.SubElement(
            body,
            "geom",
            name=f"{name}_visual",
            type="capsule",
            pos=fmt(p + r @ c),
            quat=fmt(mat_to_quat(r @ cr)),
            size=f"{radius * VISUAL_SHRINK.get(name, 0.8):.4g} {length / 2 + 1e-4:.4g}",
            **{"class": "visual"},
        )
    if link in ("RFoot", "LFoot"):
        side = link[0].lower()
        ET.SubElement(
            body,
            "geom",
            name=f"{side}_foot",
            type="box",
            size=fmt(FOOT_HALF),
            pos=fmt(FOOT_POS),
            **{"class": "collision_foot"},
        )
        z = FOOT_POS[2] - FOOT_HALF[2] + SOLE_SPHERE_RADIUS
        for i, (x, y) in enumerate(SOLE_SPHERE_XY):
            ET.SubElement(
                body,
                "geom",
                name=f"{side}_sole{i}",
                type="sphere",
                size=f"{SOLE_SPHERE_RADIUS}",
                pos=fmt((x, y, z)),
                **{"class": "collision"},
            )
    if link in ("RLowLeg", "LLowLeg"):
        side = link[0].lower()
        ET.SubElement(
            body,
            "geom",
            name=f"{side}_shin",
            type="capsule",
            fromto="0 0 -0.03 0 0 -0.17",
            size=f"{SHIN_RADIUS}",
            **{"class": "collision"},
        )
    for name, p, r in sites:
        s = ET.SubElement(body, "site", name=name, pos=fmt(p), size="0.01")
        if name not in ("imu",) and not np.allclose(r, np.eye(3)):
            s.set("quat", fmt(mat_to_quat(r)))
    order = {n: i for i, n in enumerate(JOINTS)}
    for child in sorted(children, key=lambda j: order[j["name"]]):
        emit_body(urdf, caps, body, child["child"], child)


def home_pose() -> dict[str, float]:
    """Joint angles of the kernel's walking crouch: feet under the hips, soles flat, hip-to-ankle 0.365 m."""
    d = HIP_TO_ANKLE
    knee = math.acos((d * d - THIGH**2 - SHANK**2) / (2 * THIGH * SHANK))
    hip = -math.acos((THIGH**2 + d * d - SHANK**2) / (2 * THIGH * d))
    pose = {n: 0.0 for n in JOINTS}
    for s in "RL":
        pose[f"{s}HipSag"], pose[f"{s}KneeSag"], pose[f"{s}AnkSag"] = hip, knee, -(hip + knee)
        pose[f"{s}Elbj"] = -0.3
    pose["RShLat"], pose["LShLat"] = -0.12, 0.12
    return pose


def build_robot() -> ET.Element:
    urdf, caps = Urdf(URDF), load_capsules()
    mj = ET.Element("mujoco", model="coman")
    ET.SubElement(mj, "compiler", angle="radian", autolimits="true")
    ET.SubElement(
        mj,
        "option",
        timestep=f"{TIMESTEP}",
        iterations=f"{ITERATIONS}",
        ls_iterations=f"{LS_ITERATIONS}",
        integrator="Euler",
        cone="pyramidal",
        jacobian="dense",
    )
    ET.SubElement(ET.SubElement(mj, "option"), "flag", eulerdamp="disable")
    default = ET.SubElement(ET.SubElement(mj, "default"), "default", **{"class": "coman"})
    ET.SubElement(default, "joint", damping=f"{DAMPING}", frictionloss="0")
    ET.SubElement(default, "geom", contype="0", conaffinity="0", friction=FRICTION)
    ET.SubElement(default, "site", group="4", rgba="1 0.5 0 1")
    for group, (kp, kv) in GAINS.items():
        d = ET.SubElement(default, "default", **{"class": group})
        ET.SubElement(
            d, "position", kp=f"{kp}", kv=f"{kv}", inheritrange="1", forcerange=f"{-TORQUE_LIMIT} {TORQUE_LIMIT}"
        )
    vis = ET.SubElement(default, "default", **{"class": "visual"})
    ET.SubElement(vis, "geom", group="2", rgba="0.75 0.75 0.78 1", density="0", contype="0", conaffinity="0")
    col = ET.SubElement(default, "default", **{"class": "collision"})
    ET.SubElement(col, "geom", group="3", rgba="0.9 0.3 0.2 0.5", density="0")
    foot = ET.SubElement(default, "default", **{"class": "collision_foot"})
    ET.SubElement(foot, "geom", group="2", rgba="0.2 0.2 0.25 1", density="0", priority="1")  # seen: also the look
    world = ET.SubElement(mj, "worldbody")
    emit_body(urdf, caps, world, "Waist", None)
    contact = ET.SubElement(mj, "contact")
    ET.SubElement(contact, "pair", name="feet", geom1="r_foot", geom2="l_foot")
    ET.SubElement(contact, "pair", name="shins", geom1="r_shin", geom2="l_shin")
    act = ET.SubElement(mj, "actuator")
    for name in JOINTS:
        ET.SubElement(act, "position", name=name, joint=name, **{"class": joint_group(name)})
    sensor = ET.SubElement(mj, "sensor")
    ET.SubElement(sensor, "framequat", name="imu_quat", objtype="site", objname="imu")
    ET.SubElement(sensor, "gyro", name="imu_gyro", site="imu")
    ET.SubElement(sensor, "velocimeter", name="imu_linvel", site="imu")
    ET.SubElement(sensor, "accelerometer", name="imu_acc", site="imu")
    ET.SubElement(sensor, "framepos", name="imu_pos", objtype="site", objname="imu")
    ET.SubElement(sensor, "subtreecom", name="com", body="Waist")
    ET.SubElement(sensor, "subtreelinvel", name="com_vel", body="Waist")
    pose = home_pose()
    qpos = [0, 0, HIP_TO_ANKLE + ANKLE_TO_SOLE, 1, 0, 0, 0] + [pose[n] for n in JOINTS]
    key = ET.SubElement(mj, "keyframe")
    ET.SubElement(key, "key", name="home", qpos=fmt(qpos), ctrl=fmt([pose[n] for n in JOINTS]))
    return mj


def scene(kind: str) -> ET.Element:
    """A scene: the robot (``<include>``), ground, lights, and the ground-foot contact pairs."""
    mj = ET.Element("mujoco", model=f"coman_{kind}")
    ET.SubElement(mj, "include", file="coman.xml")
    ET.SubElement(mj, "statistic", center="0 0 0.5", extent="1.2")
    visual = ET.SubElement(mj, "visual")
    ET.SubElement(visual, "headlight", diffuse="0.6 0.6 0.6", ambient="0.3 0.3 0.3", specular="0 0 0")
    ET.SubElement(visual, "global", azimuth="150", elevation="-20", offwidth="1280", offheight="960")
    asset = ET.SubElement(mj, "asset")
    ET.SubElement(
        asset,
        "texture",
        name="sky",
        type="skybox",
        builtin="gradient",
        rgb1="0.55 0.7 0.85",
        rgb2="0.15 0.2 0.3",
        width="256",
        height="256",
    )
    ET.SubElement(
        asset,
        "texture",
        name="grid",
        type="2d",
        builtin="checker",
        rgb1="0.2 0.3 0.4",
        rgb2="0.1 0.2 0.3",
        width="512",
        height="512",
        mark="edge",
        markrgb="0.8 0.8 0.8",
    )
    ET.SubElement(asset, "material", name="grid", texture="grid", texrepeat="1 1", texuniform="true", reflectance="0.1")
    world = ET.SubElement(mj, "worldbody")
    ET.SubElement(world, "light", pos="0 0 3", dir="0 0 -1", directional="true")
    grounds = ["floor"]
    if kind == "uneven":
        nrow, half, amp = UNEVEN_NROW, UNEVEN_HALF, UNEVEN_AMPLITUDE
        ET.SubElement(
            asset,
            "hfield",
            name="terrain",
            nrow=str(nrow),
            ncol=str(nrow),
            size=f"{half} {half} {amp} 0.05",
            elevation=fmt(uneven_elevation(), 4),
        )
        ET.SubElement(
            world,
            "geom",
            name="floor",
            type="hfield",
            hfield="terrain",
            material="grid",
            contype="0",
            conaffinity="0",
            friction=FRICTION,
        )
    else:
        floor = ET.SubElement(
            world,
            "geom",
            name="floor",
            type="plane",
            size="0 0 0.05",
            material="grid",
            contype="0",
            conaffinity="0",
            friction=FRICTION,
        )
        if kind in ("tilt", "rotate"):  # the platform's top face is the z = 0 ground; the floor lies below its reach
            floor.set("pos", f"0 0 {-TILT_FLOOR_DEPTH}")
    if kind == "tilt":
        ET.SubElement(asset, "mesh", name="platform_prism", vertex=fmt(prism_vertices(), 5))
        # Two stacked hinges (x then y) driven by stiff position actuators; the platform top is at z = 0.
        bx = ET.SubElement(world, "body", name="platform_x", pos=f"0 0 {-PLATFORM_THICK}")
        ET.SubElement(
            bx, "joint", name="platform_x", axis="1 0 0", range=fmt(PLATFORM_RANGE), damping="50", armature="1"
        )
        ET.SubElement(bx, "inertial", pos="0 0 0", mass="5", diaginertia="0.5 0.5 0.5")
        by = ET.SubElement(bx, "body", name="platform_y")
        ET.SubElement(
            by, "joint", name="platform_y", axis="0 1 0", range=fmt(PLATFORM_RANGE), damping="50", armature="1"
        )
        ET.SubElement(
            by,
            "geom",
            name="platform",
            type="mesh",
            mesh="platform_prism",
            rgba="0.55 0.5 0.45 1",
            contype="0",
            conaffinity="0",
            friction=FRICTION,
            mass="20",
        )
        grounds.append("platform")
        act = ET.SubElement(mj, "actuator")
        for axis in "xy":
            ET.SubElement(
                act,
                "position",
                name=f"platform_{axis}",
                joint=f"platform_{axis}",
                kp=f"{PLATFORM_KP}",
                kv=f"{PLATFORM_KV}",
                ctrlrange=fmt(PLATFORM_RANGE),
            )
    if kind == "rotate":
        ET.SubElement(asset, "mesh", name="platform_prism", vertex=fmt(prism_vertices(), 5))
        # One vertical hinge; the env drives its position actuator along yaw(t) = rate x t.
        bz = ET.SubElement(world, "body", name="platform_z", pos=f"0 0 {-PLATFORM_THICK}")
        ET.SubElement(bz, "joint", name="platform_z", axis="0 0 1", damping="50", armature="1")
        ET.SubElement(
            bz,
            "geom",
            name="platform",
            type="mesh",
            mesh="platform_prism",
            rgba="0.45 0.5 0.55 1",
            contype="0",
            conaffinity="0",
            friction=FRICTION,
            mass="20",
        )
        grounds.append("platform")
        act = ET.SubElement(mj, "actuator")
        ET.SubElement(
            act,
            "position",
            name="platform_z",
            joint="platform_z",
            kp=f"{PLATFORM_KP}",
            kv=f"{PLATFORM_KV}",
            ctrllimited="false",
        )
    contact = ET.SubElement(mj, "contact")
    for g in grounds:
        for side in "rl":
            if kind == "uneven":
                for i in range(len(SOLE_SPHERE_XY)):
                    ET.SubElement(contact, "pair", name=f"{g}_{side}_sole{i}", geom1=g, geom2=f"{side}_sole{i}")
            else:
                ET.SubElement(contact, "pair", name=f"{g}_{side}_foot", geom1=g, geom2=f"{side}_foot")
    return mj


UNEVEN_NROW = 121  # heightfield samples per side
UNEVEN_HALF = 3.0  # [m] half side of the terrain square: 6 x 6 m
UNEVEN_AMPLITUDE = 0.02  # [m] highest bump (hfield elevation range)
UNEVEN_SEED = 7

PLATFORM_RADIUS = 1.0  # [m]
PLATFORM_THICK = 0.05  # [m]; the prism spans z in [-thick, +thick] about its body, top face at world z = 0
PLATFORM_SIDES = 16
PLATFORM_RANGE = (-math.radians(15.0), math.radians(15.0))
TILT_FLOOR_DEPTH = 0.5  # [m] floor below the platform top (a 15 deg tilt lowers the rim by 0.26 m)
PLATFORM_KP, PLATFORM_KV = 20000.0, 1500.0  # [N m/rad], [N m s/rad]


def uneven_elevation() -> np.ndarray:
    """Random ground in [0, 1] (times the 0.02 m amplitude), as PyBullet's uneven-terrain examples make it.

    Independent uniform heights on a coarse 0.10 m lattice, bilinearly refined onto the 0.05 m heightfield
    grid: every sole (0.20 x 0.10 m) rests on a few lattice cells, so random spawn points give varied ground
    (local slopes and steps up to 0.02 m). Fixed seed, so that the scene file is reproducible.
    """
    rng = np.random.default_rng(UNEVEN_SEED)
    coarse_n = (UNEVEN_NROW - 1) // 2 + 1
    coarse = rng.uniform(0.0, 1.0, (coarse_n, coarse_n))
    fine = np.zeros((UNEVEN_NROW, UNEVEN_NROW))
    fine[::2, ::2] = coarse
    fine[1::2, ::2] = (coarse[:-1] + coarse[1:]) / 2
    fine[:, 1::2] = (fine[:, :-1:2] + fine[:, 2::2]) / 2
    fine = fine - fine.min()
    return (fine / fine.max()).ravel()


def prism_vertices() -> np.ndarray:
    """A convex 16-sided prism standing for the cylindrical platform (MJX collides boxes with meshes, not with
    cylinders; it warns above 20 vertices per face)."""
    ang = np.linspace(0, 2 * np.pi, PLATFORM_SIDES, endpoint=False)
    ring = np.stack([PLATFORM_RADIUS * np.cos(ang), PLATFORM_RADIUS * np.sin(ang)], -1)
    top = np.concatenate([ring, np.full((PLATFORM_SIDES, 1), PLATFORM_THICK)], -1)
    bottom = np.concatenate([ring, np.full((PLATFORM_SIDES, 1), -PLATFORM_THICK)], -1)
    return np.concatenate([top, bottom]).ravel()


HEADER = """<!--
  {what}
  GENERATED by xml/build_coman.py from xml/source/ (IIT COMAN URDF, ADVRHumanoids/iit-coman-ros-pkg @ a16270bc).
  Do not edit by hand: change the generator and rerun `python xml/build_coman.py`. Model card: xml/README.md.
  Derived from data Copyright (c) 2013, EnricoMingo, BSD-3-Clause: see xml/LICENSE_COMAN.txt.
-->
"""


def write(tree: ET.Element, path: pathlib.Path, what: str) -> None:
    ET.indent(tree, space="  ")
    path.write_text(HEADER.format(what=what) + ET.tostring(tree, encoding="unicode") + "\n")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--out", type=pathlib.Path, default=HERE, help="output folder (default: xml/)")
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    write(build_robot(), args.out / "coman.xml", "COMAN humanoid, 23 position-controlled joints + free joint.")
    write(scene("flat"), args.out / "scene_flat.xml", "Scene L1: flat ground.")
    write(scene("uneven"), args.out / "scene_uneven.xml", "Scene L2: uneven heightfield terrain, bumps up to 0.02 m.")
    write(scene("tilt"), args.out / "scene_tilt.xml", "Scene T1: platform tilting about x and y within +-15 deg.")
    write(scene("rotate"), args.out / "scene_rotate.xml", "Walking in place on a platform rotating about z.")


if __name__ == "__main__":
    main()
