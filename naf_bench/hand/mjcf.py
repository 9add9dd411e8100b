"""The Shadow Hand MJCF, read from the installed gymnasium-robotics package (never copied).

The package splits the hand over ``hand/shared.xml`` (defaults, contact pairs,
tendons, sensors, actuators), ``hand/shared_asset.xml`` (materials, meshes)
and ``hand/robot.xml`` (the body tree), with mesh paths relative to
``../stls/hand``. :func:`hand_xml` joins them into one self-contained MJCF
string with absolute mesh paths; :func:`hand_spec` turns it into an
:class:`mujoco.MjSpec` of the hand alone, mount at the origin, optionally with
the two wrist joints locked (removed, their bodies fixed at given angles).
"""

from __future__ import annotations

import importlib.util
import xml.etree.ElementTree as ET
from functools import lru_cache
from pathlib import Path

import mujoco
import numpy as np

from naf_bench.errors import NafBenchError
from naf_bench.geometry import axis_angle_quat
from naf_bench.hand.constants import HAND_JOINTS, HAND_MOUNT_BODY, PREFIX, WRIST_JOINTS

# Elements of shared.xml / shared_asset.xml the hand alone needs; the rest
# (skybox, floor materials, solver sizes, visual settings) belong to the
# package's own environments and would clash with the world's.
_SHARED_SECTIONS = ("default", "contact", "tendon", "sensor", "actuator")
_ASSET_MATERIALS = ("robot0:MatColl", "robot0:MatViz")


def gymnasium_assets_dir() -> Path:
    """The ``envs/assets`` folder of the installed gymnasium-robotics package."""
    # find_spec locates the package without importing it (its import registers
    # every gymnasium environment and prints deprecation notices).
    found = importlib.util.find_spec("gymnasium_robotics")
    if found is None or found.origin is None:
        raise NafBenchError("gymnasium-robotics is not installed; install it with `pip install gymnasium-robotics==1.4.2`")
    root = Path(found.origin).parent / "envs" / "assets"
    if not (root / "hand" / "robot.xml").is_file():
        raise NafBenchError(f"the Shadow Hand MJCF is missing from gymnasium-robotics at {root / 'hand'}")
    return root


@lru_cache(maxsize=1)
def hand_xml() -> str:
    """A self-contained MJCF string of the gymnasium-robotics Shadow Hand (24 joints, 20 actuators).

    Mesh paths are absolute; the hand mount sits at the world origin with
    identity orientation (the package places it at (1, 1.25, 0.15)).
    """
    assets = gymnasium_assets_dir()
    shared = ET.parse(assets / "hand" / "shared.xml").getroot()
    shared_asset = ET.parse(assets / "hand" / "shared_asset.xml").getroot()
    robot = ET.parse(assets / "hand" / "robot.xml").getroot()
    mesh_dir = (assets / "stls" / "hand").resolve()

    root = ET.Element("mujoco", model="shadow_hand")
    ET.SubElement(root, "compiler", angle="radian", coordinate="local", meshdir=str(mesh_dir))
    for section in _SHARED_SECTIONS:
        for element in shared.findall(section):
            root.append(element)
    asset = ET.SubElement(root, "asset")
    for element in shared_asset:
        if element.tag == "mesh":
            asset.append(element)
        elif element.tag == "material" and element.get("name") in _ASSET_MATERIALS:
            asset.append(element)
    worldbody = ET.SubElement(root, "worldbody")
    for body in robot.findall("body"):
        worldbody.append(body)
    mount = worldbody.find(f"body[@name='{HAND_MOUNT_BODY}']")
    if mount is None:
        raise NafBenchError(f"gymnasium-robotics hand has no body {HAND_MOUNT_BODY!r}")
    mount.set("pos", "0 0 0")
    mount.attrib.pop("euler", None)
    return ET.tostring(root, encoding="unicode")


def lock_wrist(spec: mujoco.MjSpec, angles_rad: tuple[float, float]) -> None:
    """Remove the wrist joints WRJ1, WRJ0 of a bare hand spec (see :func:`bare_hand_spec`) with their
    tendons, actuators and sensors, fixing their child bodies at ``angles_rad`` (WRJ1, WRJ0) in radians.

    A removed joint is perfectly rigid, unlike a joint held by an actuator or
    an equality constraint, so MuJoCo's palm pose equals the torch model's.
    """
    for name, angle in zip(WRIST_JOINTS, angles_rad):
        short = name.removeprefix(PREFIX)
        joint = spec.joint(short)
        if joint is None:
            raise NafBenchError(f"hand spec has no joint {short!r} to lock")
        lo, hi = joint.range
        if not lo <= angle <= hi:
            raise NafBenchError(f"wrist lock {name}={angle} rad is outside the joint range [{lo}, {hi}]")
        body = joint.parent
        if np.any(np.asarray(joint.pos) != 0):
            raise NafBenchError(f"cannot lock {name}: its anchor is not at its body's origin")
        rotated = np.zeros(4)
        mujoco.mju_mulQuat(rotated, np.asarray(body.quat, dtype=np.float64), axis_angle_quat(joint.axis, angle))
        body.quat = rotated.tolist()
        for tendon in list(spec.tendons):
            if tendon.name.startswith(f"T_{short}"):
                spec.delete(tendon)
        for actuator in list(spec.actuators):
            if actuator.name == f"A_{short}":
                spec.delete(actuator)
        for sensor in list(spec.sensors):
            if sensor.name == f"Sjp_{short}":
                spec.delete(sensor)
        spec.delete(joint)


def bare_hand_spec(wrist_lock_rad: tuple[float, float] | None = (0.0, 0.0)) -> mujoco.MjSpec:
    """The hand with its names stripped of ``robot0:``, to be attached with ``prefix=PREFIX``.

    (MuJoCo warns when a spec is attached with an empty prefix; stripping and
    re-adding the package's own prefix keeps every name as in its MJCF.)
    ``wrist_lock_rad=None`` keeps the wrist joints free.
    """
    spec = mujoco.MjSpec.from_string(hand_xml().replace(PREFIX, ""))
    if wrist_lock_rad is not None:
        lock_wrist(spec, (float(wrist_lock_rad[0]), float(wrist_lock_rad[1])))
    return spec


def hand_spec(wrist_lock_rad: tuple[float, float] | None = (0.0, 0.0)) -> mujoco.MjSpec:
    """A fresh MjSpec of the hand alone (names as in the package's MJCF), mount at the origin."""
    spec = mujoco.MjSpec()
    spec.modelname = "shadow_hand"
    spec.attach(bare_hand_spec(wrist_lock_rad), frame=spec.worldbody.add_frame(), prefix=PREFIX)
    return spec


@lru_cache(maxsize=1)
def hand_joint_ranges() -> np.ndarray:
    """(22, 2) lower and upper limits (rad) of the finger joints, order HAND_JOINTS, from the package's MJCF."""
    model = mujoco.MjModel.from_xml_string(hand_xml())
    ranges = np.array([model.joint(name).range for name in HAND_JOINTS], dtype=np.float64)
    ranges.setflags(write=False)
    return ranges
