"""The two servo robots the project models itself (gesturebot, lfo9) and the kit's table-lookup baseline."""

from __future__ import annotations

import importlib.util
import itertools
import math
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from retarget.decode import decode
from retarget.errors import RetargetError
from retarget.notation import Direction, Entry, Level, Score, Symbol, angle_deg
from retarget.robot import RobotModel

REPO = Path(__file__).resolve().parents[1]
URDFS = {"gesturebot": REPO / "robots/gesturebot/gesturebot.urdf", "lfo9": REPO / "robots/lfo9/lfo9.urdf"}
DOF = {"gesturebot": 12, "lfo9": 9}
ARM_PARTS = ("left_upper_arm", "left_forearm", "right_upper_arm", "right_forearm")
# Servo ids as the kits' hardware.py files number them (gestureBot/hardware.py, MSRAbot/hardware.py).
SERVO_IDS = {
    "gesturebot": {"head_pitch": 1, "head_yaw": 2, "torso_yaw": 3, "hip_pitch": 4, "r_shoulder_pitch": 5,
                   "r_shoulder_roll": 6, "r_upper_arm_twist": 7, "r_elbow": 8, "l_shoulder_pitch": 9,
                   "l_shoulder_roll": 10, "l_upper_arm_twist": 11, "l_elbow": 12},
    "lfo9": {"torso_yaw": 1, "head_yaw": 2, "head_pitch": 3, "r_shoulder_pitch": 4, "r_shoulder_roll": 5,
             "r_elbow": 6, "l_shoulder_pitch": 7, "l_shoulder_roll": 8, "l_elbow": 9},
}
CELLS = [Symbol(d, lv) for d in Direction for lv in Level if not (d is Direction.PLACE and lv is Level.MIDDLE)]


def _table_module():
    """problems/baselines/table_lookup.py, loaded from its file (problems/ is not a package on sys.path)."""
    name = "problems_baselines_table_lookup"
    if name not in sys.modules:
        spec = importlib.util.spec_from_file_location(name, REPO / "problems/baselines/table_lookup.py")
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        spec.loader.exec_module(module)
    return sys.modules[name]


@pytest.fixture(scope="module", params=["gesturebot", "lfo9"])
def robot(request) -> RobotModel:
    return RobotModel.load(request.param)


def _score(states: dict[str, Symbol]) -> Score:
    return Score(parts={p: [Entry(0.0, 1.0, s)] for p, s in states.items()})


@pytest.mark.parametrize("name", ["gesturebot", "lfo9"])
def test_urdf_loads_in_pinocchio_with_dof_and_collision_geometry(name):
    model = pin.buildModelFromUrdf(str(URDFS[name]))
    assert model.nq == model.nv == DOF[name]
    assert np.all(np.isfinite(model.lowerPositionLimit)) and np.all(model.lowerPositionLimit < model.upperPositionLimit)
    assert np.all(model.velocityLimit > 0)
    geom = pin.buildGeomFromUrdf(model, str(URDFS[name]), pin.COLLISION)
    with_geometry = {model.frames[g.parentFrame].name for g in geom.geometryObjects}
    for link in ("torso_link", "head_link", "l_upper_arm_link", "l_forearm_link", "r_upper_arm_link", "r_forearm_link"):
        assert link in with_geometry


@pytest.mark.parametrize("name", ["gesturebot", "lfo9"])
def test_no_link_touches_another_at_rest_or_arms_out(name):
    r = RobotModel.load(name)
    gm = r.collision_model.copy()
    gm.addAllCollisionPairs()
    gd = pin.GeometryData(gm)
    arms_out = r.full_q(r.rest)
    for joint in ("l_shoulder_roll", "r_shoulder_roll"):
        arms_out[r.model.idx_qs[r.model.getJointId(joint)]] = 0.0
    for q in (r.q_rest_full, arms_out):
        pin.computeDistances(r.model, r.data, gm, gd, q)
        d = np.array([res.min_distance for res in gd.distanceResults])
        assert d.min() > 0.0, [(gm.geometryObjects[p.first].name, gm.geometryObjects[p.second].name)
                              for p, x in zip(gm.collisionPairs, d) if x <= 0]


def test_tomls_load_and_map_their_parts(robot):
    assert set(robot.parts) == set(ARM_PARTS) | {"head"}
    assert robot.dof == DOF[robot.name] - (robot.name == "gesturebot")   # the hip lean is not decoded
    dirs = robot.segment_directions(robot.rest)
    for part in ARM_PARTS:   # the kits' start pose has the arms hanging
        assert Symbol.from_vector(dirs[part]) == Symbol("place", "low")
    assert Symbol.from_vector(dirs["head"]) == Symbol("forward", "middle")   # the head looks ahead


@pytest.mark.parametrize("pose", ["hanging", "sideways"])
def test_known_poses_decode_to_their_cells(robot, pose):
    if pose == "hanging":
        states = {p: Symbol("place", "low") for p in ARM_PARTS}
    else:
        states = {p: Symbol("left" if p.startswith("left") else "right", "middle") for p in ARM_PARTS}
    kp = decode(_score(states), robot)
    q = kp.q[0]
    assert np.all(q >= robot.limits.lower - 1e-9) and np.all(q <= robot.limits.upper + 1e-9)
    for part, sym in states.items():
        report = kp.parts[0][part]
        assert report["achieved"] == [sym.direction.value, sym.level.value]
        assert report["error_deg"] < 2.0


def test_servo_maps_cover_every_joint_with_the_kits_ids_inside_the_limits(robot):
    servo_map = robot.servo_map
    m = robot.model
    movable = [m.names[j] for j in range(1, m.njoints) if m.nqs[j] == 1]
    assert sorted(servo_map.joints) == sorted(movable)
    assert {s.joint: s.id for s in servo_map.servos} == SERVO_IDS[robot.name]
    assert len(set(servo_map.ids)) == len(servo_map.ids)
    for s in servo_map.servos:
        assert s.model.tick_min <= s.min < s.max <= s.model.tick_max
        jid = m.getJointId(s.joint)
        lo, hi = s.radian_range()
        assert m.lowerPositionLimit[m.idx_qs[jid]] - 1e-9 <= lo < hi <= m.upperPositionLimit[m.idx_qs[jid]] + 1e-9
        assert s.to_ticks(0.0) == round(s.offset)


def test_servo_bus_settings():
    gb, lfo = RobotModel.load("gesturebot").servo_map, RobotModel.load("lfo9").servo_map
    assert (gb.protocol, gb.baud, gb.servos[0].model.name) == ("dynamixel2", 1_000_000, "XL-320")
    assert (lfo.protocol, lfo.baud, lfo.servos[0].model.name) == ("futaba_rs30x", 115_200, "RS303MR")
    # XL-320: tick 512 is the centre and 1023 ticks span 300 degrees.
    assert gb.by_id(9).to_ticks(math.radians(90.0)) == 512 + round(90 * 1024 / 300)
    # RS303MR: 0.1-degree ticks around 0.
    assert lfo.by_id(7).to_ticks(math.radians(-45.0)) == -450


def test_table_lookup_angles_stay_inside_the_limits_for_every_cell(robot):
    tl = _table_module()
    for part in ARM_PARTS + ("head",):
        for cell in CELLS:
            kp = tl.table_keyposes(_score({part: cell}), robot)
            assert np.all(kp.q >= robot.limits.lower - 1e-12) and np.all(kp.q <= robot.limits.upper + 1e-12), (part, cell)


def test_table_lookup_gives_the_kits_own_start_pose_for_hanging_arms():
    tl = _table_module()
    r = RobotModel.load("gesturebot")
    kp = tl.table_keyposes(_score({p: Symbol("place", "low") for p in ARM_PARTS}), r)
    q = dict(zip(kp.joint_names, np.degrees(kp.q[0])))
    # gestureBot.py's servoTargets at start: rshoulder 5, rarm 90, lshoulder -5, larm -90 (degrees).
    assert q["r_shoulder_pitch"] == pytest.approx(5.0) and q["r_shoulder_roll"] == pytest.approx(90.0)
    assert q["l_shoulder_pitch"] == pytest.approx(-5.0) and q["l_shoulder_roll"] == pytest.approx(-90.0)
    assert all(p["achieved"] == ["place", "low"] for p in kp.parts[0].values())


def test_table_lookup_points_gesturebot_where_its_formulas_are_not_clamped():
    tl = _table_module()
    r = RobotModel.load("gesturebot")
    for upper, fore in [("place low", "forward middle"), ("forward low", "forward middle"), ("left low", "forward middle"),
                        ("forward middle", "forward high"), ("left_forward low", "forward middle")]:
        cu, cf = Symbol(*upper.split()), Symbol(*fore.split())
        kp = tl.table_keyposes(_score({"left_upper_arm": cu, "left_forearm": cf}), r)
        d = r.segment_directions(kp.q[0])
        assert angle_deg(d["left_upper_arm"], cu.vector()) < 5.0 + 1e-6   # place low is 175 deg in the kit
        assert angle_deg(d["left_forearm"], cf.vector()) < 1e-6


def test_table_lookup_reproduces_the_kits_servo_formulas_exactly_before_clamping():
    tl = _table_module()
    r = RobotModel.load("gesturebot")
    worst = 0.0
    for cu, cf in itertools.product(CELLS, CELLS):
        servos = tl.TableRobot("gesturebot", static_elbow=False).servo_targets(
            {"head": (0.0, 0.0), "lelbow": tl.arm_angles(cu), "lwrist": tl.arm_angles(cf),
             "relbow": tl.arm_angles(cu), "rwrist": tl.arm_angles(cf)})
        q = r.q_rest_full.copy()
        for key, (joint, _, _) in tl.GESTUREBOT.items():
            q[r.model.idx_qs[r.model.getJointId(joint)]] = servos[key]
        pin.framesForwardKinematics(r.model, r.data, q)
        frames = [f"{s}_{n}" for s in "lr" for n in ("upper_arm_link", "forearm_link", "hand_tip")]
        pos = {f: r.data.oMf[r.model.getFrameId(f)].translation for f in frames}
        for s in "lr":
            worst = max(worst, angle_deg(pos[f"{s}_forearm_link"] - pos[f"{s}_upper_arm_link"], cu.vector()),
                        angle_deg(pos[f"{s}_hand_tip"] - pos[f"{s}_forearm_link"], cf.vector()))
    assert worst < 5.0 + 1e-6   # only the kit's 5-degree place high/low offsets remain


def test_table_lookup_is_only_for_the_kits_robots():
    tl = _table_module()
    other = RobotModel.from_urdf(URDFS["lfo9"], body_frame="chest", name="other")
    with pytest.raises(RetargetError, match="no lookup table"):
        tl.table_keyposes(_score({}), other)


def test_table_lookup_keeps_the_last_shoulder_pitch_where_the_arm_points_straight_sideways():
    tl = _table_module()
    r = RobotModel.load("gesturebot")
    score = Score(parts={"left_upper_arm": [Entry(0.0, 1.0, Symbol("forward", "middle")),
                                            Entry(1.0, 2.0, Symbol("left", "middle"))]})
    kp = tl.table_keyposes(score, r)
    pitch = np.degrees(kp.q[:, kp.joint_names.index("l_shoulder_pitch")])
    # forward/middle puts the pitch at -90; left/middle leaves atan2 undefined and the kit reuses the last
    # value, which its right arm (hanging, 175 deg) wrote last because both arms share that memory: -5.
    assert pitch == pytest.approx([-90.0, -5.0])
    assert kp.parts[1]["left_upper_arm"]["achieved"] == ["left", "middle"]


def test_servo_map_defaults_and_id_ranges_are_the_codecs():
    from retarget.errors import InputError
    from retarget.servo import CODECS
    from retarget.servo.config import parse_servo_map

    for protocol, model in (("futaba_rs30x", "RS303MR"), ("dynamixel2", "XL-320")):
        codec = CODECS[protocol]
        servo = {"protocol": protocol, "model": model, "map": [{"id": codec.id_range.start, "joint": "a"}]}
        assert parse_servo_map({"servo": servo}).baud == codec.default_baud   # no baud given
        servo["map"][0]["id"] = codec.id_range.stop
        with pytest.raises(InputError, match=f"servo id {codec.id_range.stop} out of range"):
            parse_servo_map({"servo": servo})
    assert CODECS["futaba_rs30x"].default_baud == 115_200 and 0 not in CODECS["futaba_rs30x"].id_range
