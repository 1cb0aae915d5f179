"""Build the MJCF of one connector in one setup, from boxes only (convex parts, no meshes).

Scene, in the socket frame (origin at the centre of the mouth, z up):

- the socket: a cavity of (plug + clearance), ``depth`` deep, with walls of ``wall`` thickness and
  a 45° mouth chamfer made of three boxes per wall (an inner strip, an outer strip and a tilted box
  whose face is the chamfer), a floor, and a key slot in the +y wall;
- the plug: a box with a key rib on its +y face, welded to a 1 kg flange. The flange is driven in
  6 DoF by three slides and three hinges anchored at the plug tip (the compliance point), tracked
  by stiff, critically damped position servos: a floating wrist;
- ``car_door``: the socket is fixed on a panel; ``positioning``: the socket and its stage plate
  are a mocap body that the env moves at reset, like the paper's 3-axis positioning system;
- one fixed grayscale camera looking at the socket from the front at 60° elevation, with a field
  of view sized to the tolerance region. Colours give grey-level contrast: light plug, dark
  socket, mid-grey panel. Nothing marks the goal pose.

The contact parameters are those that held in the measured feasibility probe (SIM_NOTES.md):
MuJoCo's default solref/solimp let a plug sink ~0.2 mm into the walls, as much as the clearance.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from connector_bc.connectors import ConnectorSpec
from connector_bc.sim.realism import OFFSCREEN_SIDE

SETUPS = ("car_door", "positioning")

TIMESTEP = 0.002  # s: the robot's 500 Hz control rate, one controller tick per physics step
FLANGE_MASS = 1.0  # kg; a lighter flange triples penetration (SIM_NOTES)
SERVO_KP_LIN = 2.0e4  # N/m, position servo of the wrist
SERVO_KP_ROT = 50.0  # N·m/rad
CAMERA_ELEVATION_DEG = 45.0

GRAY_PLUG = 0.92
GRAY_SOCKET = 0.12
GRAY_PANEL = 0.55
GRAY_FLANGE = 0.35


@dataclass(frozen=True)
class SceneInfo:
    """Names and numbers the env needs from the built scene."""

    xml: str
    flange_inertia: float  # kg·m², about the tip, for the rotational servo damping
    camera_fovy: float  # deg


def _fmt(*values: float) -> str:
    return " ".join(f"{v:.6g}" for v in values)


def _box(name: str, pos, size, gray: float, *, collide: bool = True, euler=None, extra: str = "") -> str:
    rot = f' euler="{_fmt(*euler)}"' if euler is not None else ""
    cls = "contact" if collide else "visual"
    return (f'<geom name="{name}" class="{cls}" type="box" pos="{_fmt(*pos)}" size="{_fmt(*size)}"{rot} '
            f'rgba="{gray} {gray} {gray} 1"{extra}/>')


def _wall_boxes(prefix: str, axis: int, sign: int, inner: float, span: tuple[float, float],
                depth: float, wall: float, chamfer: float) -> list[str]:
    """One chamfered wall, normal to ``axis`` (0 = x, 1 = y) on side ``sign``, spanning ``span``
    along the other horizontal axis. ``inner`` is the distance of its inner face from the centre."""
    lo, hi = span
    mid, half_len = (lo + hi) / 2, (hi - lo) / 2

    def place(normal_pos: float, z: float) -> tuple[float, float, float]:
        return (sign * normal_pos, mid, z) if axis == 0 else (mid, sign * normal_pos, z)

    def size(half_normal: float, half_z: float) -> tuple[float, float, float]:
        return (half_normal, half_len, half_z) if axis == 0 else (half_len, half_normal, half_z)

    boxes = [
        # inner strip: full thickness, from the floor up to the chamfer's lower edge
        _box(f"{prefix}_inner", place(inner + wall / 2, -(depth + chamfer) / 2),
             size(wall / 2, (depth - chamfer) / 2), GRAY_SOCKET),
        # outer strip: behind the chamfer, from the chamfer's lower edge to the mouth
        _box(f"{prefix}_outer", place(inner + chamfer + (wall - chamfer) / 2, -chamfer / 2),
             size((wall - chamfer) / 2, chamfer / 2), GRAY_SOCKET),
    ]
    # tilted box whose face is the 45° chamfer from (inner, -chamfer) to (inner + chamfer, 0)
    thick = chamfer / 2
    centre_n = inner + chamfer / 2 + thick / math.sqrt(2)
    centre_z = -chamfer / 2 - thick / math.sqrt(2)
    half_slant = chamfer * math.sqrt(2) / 2
    if axis == 0:
        euler = (0.0, -45.0 * sign, 0.0)
        sz = (half_slant, half_len, thick)
    else:
        euler = (45.0 * sign, 0.0, 0.0)
        sz = (half_len, half_slant, thick)
    boxes.append(_box(f"{prefix}_chamfer", place(centre_n, centre_z), sz, GRAY_SOCKET, euler=euler))
    return boxes


def socket_geoms(spec: ConnectorSpec) -> list[str]:
    s, k = spec.socket, spec.key
    cav_w, cav_h = spec.cavity
    cx, cy = cav_w / 2, cav_h / 2
    d, t, ch = s.depth, s.wall, s.chamfer
    geoms: list[str] = []
    # ±x walls span the full outer length in y; ±y walls fit between them
    for sign in (1, -1):
        geoms += _wall_boxes(f"wall_x{'p' if sign > 0 else 'n'}", 0, sign, cx, (-(cy + t), cy + t), d, t, ch)
    geoms += _wall_boxes("wall_yn", 1, -1, cy, (-cx, cx), d, t, ch)
    # +y wall, split around the key slot; the slot is the rib plus the clearance, and has a back wall
    slot_half = (k.width + s.clearance) / 2
    slot_lo, slot_hi = k.offset - slot_half, k.offset + slot_half
    geoms += _wall_boxes("wall_yp_a", 1, 1, cy, (-cx, slot_lo), d, t, ch)
    geoms += _wall_boxes("wall_yp_b", 1, 1, cy, (slot_hi, cx), d, t, ch)
    slot_depth = k.height + s.clearance / 2
    back = t - slot_depth
    geoms.append(_box("slot_back", (k.offset, cy + slot_depth + back / 2, -d / 2),
                      (slot_half, back / 2, d / 2), GRAY_SOCKET))
    # the floor of the cavity, part of the socket so that it moves with the stage
    floor_t = 0.002
    geoms.append(_box("socket_floor", (0, 0, -d - floor_t / 2), (cx + t, cy + t, floor_t / 2), GRAY_SOCKET))
    return geoms


def plug_geoms(spec: ConnectorSpec) -> list[str]:
    p, k = spec.plug, spec.key
    rib_len = p.length - k.setback
    return [
        _box("plug", (0, 0, p.length / 2), (p.width / 2, p.height / 2, p.length / 2), GRAY_PLUG),
        _box("plug_key", (k.offset, p.height / 2 + k.height / 2, k.setback + rib_len / 2),
             (k.width / 2, k.height / 2, rib_len / 2), GRAY_PLUG),
        # a dark latch stripe on the camera side: real housings have one, and its edge shows yaw
        _box("plug_latch", (0, -p.height / 2 - 0.0001, 0.35 * p.length),
             (0.35 * p.width, 0.0001, 0.08 * p.length), 0.3, collide=False),
    ]


def _look_at(pos: np.ndarray, target: np.ndarray) -> str:
    forward = (target - pos) / np.linalg.norm(target - pos)
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    return _fmt(*right, *up)


def build_scene(spec: ConnectorSpec, setup: str, webcam=None, image_size: int = 224,
                offscreen: int = OFFSCREEN_SIDE) -> SceneInfo:
    """``webcam``: a ``realism.CameraFactor`` that is on places the camera as a webcam (its distance,
    fovy and elevation, aimed at the mouth) instead of framing the tolerance region. ``offscreen``:
    the side of the offscreen buffer, at least the largest render that will be made from it. The
    pixels do not depend on it, the time does: llvmpipe spends time per frame on the whole buffer
    (a 192 px frame: 2.4 ms CPU with 2048, 2.0 with 192, loaded 2-core VM)."""
    if setup not in SETUPS:
        raise ValueError(f"unknown setup {setup!r}; known: {', '.join(SETUPS)}")
    p, s, tol = spec.plug, spec.socket, spec.tolerance
    cav_w, cav_h = spec.cavity
    outer_w, outer_h = cav_w + 2 * s.wall, cav_h + 2 * s.wall

    # camera: the view spans the socket, the lateral tolerance and the plug, with a margin
    span = max(outer_w, outer_h) + tol.lateral_range + 0.5 * p.width
    distance = 3.0 * span
    elev = math.radians(CAMERA_ELEVATION_DEG)
    target = np.array([0.0, 0.0, 0.25 * tol.axial_min])
    cam_pos = target + distance * np.array([0.0, -math.cos(elev), math.sin(elev)])
    fovy = math.degrees(2 * math.atan(span / 2 / distance))
    if webcam is not None and webcam.enabled:
        elev = math.radians(webcam.elevation)
        target = np.zeros(3)  # a user aims the webcam at the socket
        cam_pos = target + webcam.distance * np.array([0.0, -math.cos(elev), math.sin(elev)])
        fovy = webcam.render_fovy(image_size)
    offscreen = min(int(offscreen), OFFSCREEN_SIDE)

    ts = TIMESTEP
    friction = spec.friction
    flange_r = 0.6 * max(p.width, p.height)
    flange_inertia = FLANGE_MASS * (flange_r**2 / 2 + (p.length + 0.01) ** 2)
    kv_lin = 2 * math.sqrt(SERVO_KP_LIN * FLANGE_MASS)
    kv_rot = 2 * math.sqrt(SERVO_KP_ROT * flange_inertia)

    panel_gray = GRAY_PANEL
    if setup == "car_door":
        # the door panel is the world; the socket is fixed on it
        support = _box("panel", (0, 0, -s.depth - 0.002 - 0.005), (0.15, 0.15, 0.005), panel_gray)
        stage = ""
    else:
        # a table, and a stage plate that moves with the socket
        support = _box("table", (0, 0, -s.depth - 0.002 - 0.006 - 0.01), (0.15, 0.15, 0.01), 0.4)
        stage = _box("stage", (0, 0, -s.depth - 0.002 - 0.003), (outer_w, outer_h, 0.003), panel_gray)

    # the wrist is drawn slim and set back so it does not hide the plug from the camera
    flange_geoms = [
        _box("flange", (0, 0.25 * p.height, p.length + 0.006), (0.2 * p.width, 0.25 * p.height, 0.006), GRAY_FLANGE,
             collide=False),
        _box("finger_a", (0, p.height / 2 + 0.002, 0.85 * p.length), (0.15 * p.width, 0.002, 0.15 * p.length + 0.001),
             GRAY_FLANGE, collide=False),
        _box("finger_b", (0, -p.height / 2 - 0.002, 0.85 * p.length), (0.15 * p.width, 0.002, 0.15 * p.length + 0.001),
             GRAY_FLANGE, collide=False),
    ]
    joints = "\n".join(
        f'<joint name="{n}" type="{t}" axis="{a}" pos="0 0 0" damping="0" armature="0"/>'
        for n, t, a in [("tx", "slide", "1 0 0"), ("ty", "slide", "0 1 0"), ("tz", "slide", "0 0 1"),
                        ("rx", "hinge", "1 0 0"), ("ry", "hinge", "0 1 0"), ("rz", "hinge", "0 0 1")]
    )
    actuators = "\n".join(
        f'<position name="servo_{n}" joint="{n}" kp="{kp:.6g}" kv="{kv:.6g}" ctrlrange="-1 1" ctrllimited="false"/>'
        for n, kp, kv in [("tx", SERVO_KP_LIN, kv_lin), ("ty", SERVO_KP_LIN, kv_lin), ("tz", SERVO_KP_LIN, kv_lin),
                          ("rx", SERVO_KP_ROT, kv_rot), ("ry", SERVO_KP_ROT, kv_rot), ("rz", SERVO_KP_ROT, kv_rot)]
    )
    # tool frame at the plug: z along the insertion direction (world -z), x along the plug's width
    tool_quat = "0 1 0 0"  # 180° about x
    xml = f"""
<mujoco model="connector_{spec.name}_{setup}">
  <compiler angle="degree" autolimits="true"/>
  <option timestep="{ts}" integrator="implicitfast" cone="elliptic" impratio="1"
          iterations="50" ls_iterations="20"/>
  <visual>
    <quality shadowsize="0" offsamples="0"/>
    <headlight ambient="0.45 0.45 0.45" diffuse="0.5 0.5 0.5" specular="0 0 0"/>
    <global offwidth="{offscreen}" offheight="{offscreen}"/>
  </visual>
  <default>
    <default class="contact">
      <geom condim="4" friction="{friction} 0.005 0.0001" solref="{2 * ts} 1"
            solimp="0.95 0.99 0.0002 0.5 2" margin="0" contype="1" conaffinity="1" density="0"/>
    </default>
    <default class="visual">
      <geom contype="0" conaffinity="0" density="0" group="1"/>
    </default>
  </default>
  <worldbody>
    <light name="key_light" directional="true" pos="0 -0.2 0.5" dir="0 0.4 -1" diffuse="0.5 0.5 0.5"
           castshadow="false"/>
    <camera name="cam" pos="{_fmt(*cam_pos)}" xyaxes="{_look_at(cam_pos, target)}" fovy="{fovy:.6g}"/>
    {support}
    <body name="socket" mocap="true" pos="0 0 0">
      {stage}
      {chr(10).join(socket_geoms(spec))}
    </body>
    <body name="flange" pos="0 0 0" gravcomp="1">
      {joints}
      <inertial pos="0 0 {p.length + 0.006:.6g}" mass="{FLANGE_MASS}" diaginertia="{_fmt(flange_inertia, flange_inertia, flange_inertia)}"/>
      {chr(10).join(flange_geoms)}
      <body name="plug" pos="0 0 0">
        <inertial pos="0 0 {p.length / 2:.6g}" mass="{p.mass:.6g}"
                  diaginertia="{_fmt(*(p.mass * (a**2 + b**2) / 12 for a, b in [(p.height, p.length), (p.width, p.length), (p.width, p.height)]))}"/>
        {chr(10).join(plug_geoms(spec))}
        <site name="ft" pos="0 0 {p.length:.6g}" quat="{tool_quat}" size="0.001"/>
        <site name="tcp" pos="0 0 0" quat="{tool_quat}" size="0.001"/>
      </body>
    </body>
  </worldbody>
  <contact>
    <exclude body1="flange" body2="plug"/>
  </contact>
  <actuator>
    {actuators}
  </actuator>
  <sensor>
    <force name="ft_force" site="ft"/>
    <torque name="ft_torque" site="ft"/>
  </sensor>
</mujoco>
"""
    return SceneInfo(xml=xml, flange_inertia=flange_inertia, camera_fovy=fovy)
