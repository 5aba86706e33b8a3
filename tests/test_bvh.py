"""BVH reader: parsing, forward kinematics on known poses, rig-name rules per naming scheme, units, errors."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from retarget.errors import InputError
from retarget.io import bvh, read_capture
from retarget.notation import body_frames

DATA = Path(__file__).parent / "data"
REAL = "bvh/AV_8Walk_Meredith_HVHA_Rep1.bvh"
ARMS = ("shoulder_left", "elbow_left", "wrist_left", "shoulder_right", "elbow_right", "wrist_right")


def rig(motion, joint: str) -> list[str]:
    """Rig joint names a canonical joint was read from."""
    return motion.meta["rig_joints"][joint]


# ---------------------------------------------------------------------------------------------------
# The real capture (MotionBuilder names: LeftShoulder = clavicle, LeftArm = shoulder joint; inches)


@pytest.fixture(scope="module")
def real(shared_data):
    return bvh.read(shared_data / REAL)


def test_real_counts_and_times(shared_data, real):
    parsed = bvh.parse((shared_data / REAL).read_text(), shared_data / REAL)
    assert sum(not e for e in parsed.skeleton.end_site) == 23
    assert parsed.frames.shape == (1064, parsed.skeleton.n_channels)
    assert real.n_frames == 1064
    assert real.meta["frame_time"] == pytest.approx(0.008333)
    assert real.meta["fps"] == pytest.approx(120.0, abs=0.01)
    assert np.allclose(np.diff(real.times), 0.008333)
    assert real.times[0] == 0.0 and real.duration == pytest.approx(1063 * 0.008333)
    assert real.meta["units"] == "inch" and real.meta["scale"] == 0.0254
    assert real.up_axis == "y" and real.meta["up_sign"] == 1


def test_real_mapping_reads_leftshoulder_as_clavicle(real):
    assert rig(real, "shoulder_left") == ["LeftArm"]
    assert rig(real, "elbow_left") == ["LeftForeArm"]
    assert rig(real, "wrist_left") == ["LeftHand"]
    assert rig(real, "shoulder_right") == ["RightArm"]
    assert rig(real, "spine_shoulder") == ["LeftShoulder", "RightShoulder"]
    assert rig(real, "hand_tip_left") == ["LeftHand_End/End Site"]
    assert rig(real, "spine_base") == ["Hips"]
    assert rig(real, "foot_right") == ["RightToeBase"]
    assert set(ARMS) <= set(real.joints)


def test_real_proportions_are_human(real):
    def length(a, b):
        return np.linalg.norm(real.joint(a) - real.joint(b), axis=1)

    for side in ("left", "right"):
        upper = length(f"shoulder_{side}", f"elbow_{side}")
        assert 0.25 < upper.min() and upper.max() < 0.35
        forearm = length(f"elbow_{side}", f"wrist_{side}")
        assert 0.18 < forearm.min() and forearm.max() < 0.32
        thigh = length(f"hip_{side}", f"knee_{side}")
        assert 0.35 < thigh.min() and thigh.max() < 0.55
    width = length("shoulder_left", "shoulder_right")
    assert 0.3 < width.min() and width.max() < 0.45
    height = real.joint("head")[:, 1] - np.minimum(real.joint("foot_left")[:, 1], real.joint("foot_right")[:, 1])
    assert 1.4 < np.median(height) < 1.95


def test_real_arms_hang_down_and_left_is_left(real):
    up = np.array([0.0, 1.0, 0.0])
    for side in ("left", "right"):
        drop = (real.joint(f"shoulder_{side}") - real.joint(f"elbow_{side}")) @ up
        assert np.mean(drop > 0.15) > 0.95  # walking: the upper arm hangs below the shoulder
        assert np.all((real.joint(f"shoulder_{side}") - real.joint(f"wrist_{side}")) @ up > 0.2)
    toes = 0.5 * (real.joint("foot_left") - real.joint("ankle_left") + real.joint("foot_right")
                  - real.joint("ankle_right"))
    left_of_feet = np.cross(up, toes)  # left = up x forward
    across = real.joint("shoulder_left") - real.joint("shoulder_right")
    assert np.mean(np.sum(across * left_of_feet, axis=1) > 0) > 0.9
    _, frames = body_frames(real.joint("shoulder_left"), real.joint("shoulder_right"),
                            real.joint("spine_base"), real.joint("spine_shoulder"))
    assert np.mean(np.sum(frames[:, :, 0] * toes, axis=1) > 0) > 0.9  # the chest faces where the feet point
    assert np.mean(frames[:, :, 2] @ up) > 0.95


def test_real_capture_encodes_to_a_walk_score(real):
    """The walk, notated: both upper arms stay low (hanging, swinging) in every state."""
    from retarget.observe import encode

    score = encode(real)
    for part in ("left_upper_arm", "right_upper_arm", "left_forearm", "right_forearm", "left_hand", "head"):
        assert score.parts[part], part
    for part in ("left_upper_arm", "right_upper_arm"):
        assert all(e.symbol.level.value == "low" for e in score.parts[part])
    assert all(0.0 <= e.end <= real.duration + 1e-9 for e in score.parts["left_forearm"])


def test_read_capture_dispatches_to_bvh(shared_data):
    motion = read_capture(shared_data / REAL)
    assert motion.n_frames == 1064 and motion.source.endswith(".bvh")


# ---------------------------------------------------------------------------------------------------
# Own files: known poses, exact positions (metres)


def test_cmu_scheme_zxy_order_known_poses():
    m = bvh.read(DATA / "cmu_zxy.bvh")
    assert rig(m, "shoulder_left") == ["LeftShoulder"]  # CMU: LeftShoulder is the shoulder joint
    assert rig(m, "elbow_left") == ["LeftElbow"] and rig(m, "wrist_left") == ["LeftWrist"]
    assert rig(m, "spine_shoulder") == ["LeftCollar", "RightCollar"]
    assert rig(m, "hip_left") == ["LeftHip"] and rig(m, "foot_left") == ["LeftAnkle/End Site"]
    assert m.meta["units"] == "cm" and m.up_axis == "y" and m.meta["fps"] == pytest.approx(30.0, abs=1e-3)
    assert m.times.tolist() == pytest.approx([0.0, 0.033333, 0.066666, 0.099999])
    p = {j: m.joint(j) for j in m.joints}
    # frame 0: T pose; root at 95 cm; arms along +-x
    assert p["shoulder_left"][0] == pytest.approx([0.18, 1.43, 0.0])
    assert p["wrist_right"][0] == pytest.approx([-0.73, 1.43, 0.0])
    assert p["hand_tip_left"][0] == pytest.approx([0.91, 1.43, 0.0])
    assert p["spine_shoulder"][0] == pytest.approx([0.0, 1.43, 0.0])
    assert p["head"][0] == pytest.approx([0.0, 1.68, 0.0])
    # frame 1: upper arms hang down, elbows bent 90 degrees forward (+z)
    assert p["elbow_left"][1] == pytest.approx([0.18, 1.13, 0.0])
    assert p["wrist_left"][1] == pytest.approx([0.18, 1.13, 0.25])
    assert p["hand_tip_left"][1] == pytest.approx([0.18, 1.13, 0.43])
    assert p["elbow_right"][1] == pytest.approx([-0.18, 1.13, 0.0])
    assert p["wrist_right"][1] == pytest.approx([-0.18, 1.13, 0.25])
    # frame 2: LeftShoulder Z=90 X=90 composed as Rz @ Rx (upper arm up); LeftElbow Z=90 -> forearm forward
    assert p["elbow_left"][2] == pytest.approx([0.18, 1.73, 0.0])
    assert p["wrist_left"][2] == pytest.approx([0.18, 1.73, 0.25])
    # frame 3: root moved to (100, 95, 50) cm and turned 90 degrees about y: x -> -z
    assert p["shoulder_left"][3] == pytest.approx([1.0, 1.43, 0.32])
    assert p["wrist_left"][3] == pytest.approx([1.0, 1.43, -0.23])


def test_mixamo_prefix_scheme():
    m = bvh.read(DATA / "mixamo_prefix.bvh")
    assert rig(m, "shoulder_left") == ["mixamorig:LeftArm"]  # not mixamorig:LeftShoulder, the clavicle
    assert rig(m, "elbow_left") == ["mixamorig:LeftForeArm"]
    assert rig(m, "wrist_left") == ["mixamorig:LeftHand"]
    assert rig(m, "hand_left") == ["mixamorig:LeftHandMiddle1"]
    assert rig(m, "hand_tip_left") == ["mixamorig:LeftHandMiddle2/End Site"]
    assert rig(m, "thumb_right") == ["mixamorig:RightHandThumb1/End Site"]
    assert rig(m, "neck") == ["mixamorig:Neck"] and rig(m, "head") == ["mixamorig:HeadTop_End"]
    assert rig(m, "spine_mid") == ["mixamorig:Spine1"] and rig(m, "foot_left") == ["mixamorig:LeftToeBase"]
    assert m.meta["units"] == "cm" and m.up_axis == "y"
    # frame 1: left upper arm down (Z=-90), forearm bent forward (Y=-90 in its own frame)
    assert m.joint("shoulder_left")[1] == pytest.approx([0.18, 1.41, 0.0])
    assert m.joint("elbow_left")[1] == pytest.approx([0.18, 1.13, 0.0])
    assert m.joint("wrist_left")[1] == pytest.approx([0.18, 1.13, 0.25])
    assert m.joint("hand_tip_left")[1] == pytest.approx([0.18, 1.13, 0.41])
    assert m.joint("wrist_right")[1] == pytest.approx([-0.71, 1.41, 0.0])


def test_cc_base_scheme_z_up_metres_twist_siblings():
    m = bvh.read(DATA / "cc_base_zup.bvh")
    assert rig(m, "shoulder_left") == ["CC_Base_L_Upperarm"]
    assert rig(m, "elbow_left") == ["CC_Base_L_Forearm"]
    assert rig(m, "wrist_left") == ["CC_Base_L_Hand"]
    assert rig(m, "spine_shoulder") == ["CC_Base_L_Clavicle", "CC_Base_R_Clavicle"]
    assert rig(m, "spine_base") == ["CC_Base_Hip"]  # not the root at the floor
    assert rig(m, "neck") == ["CC_Base_NeckTwist01"] and rig(m, "knee_right") == ["CC_Base_R_Calf"]
    assert m.meta["units"] == "m" and m.up_axis == "z"
    assert m.joint("spine_base")[0] == pytest.approx([0.0, 0.0, 0.95])
    # frame 1: upper arm down (Y=90), forearm forward to -y (Z=-90); the twist bones' own rotations do nothing
    assert m.joint("elbow_left")[1] == pytest.approx([0.18, 0.0, 1.12])
    assert m.joint("wrist_left")[1] == pytest.approx([0.18, -0.25, 1.12])
    assert m.joint("hand_tip_left")[1] == pytest.approx([0.18, -0.41, 1.12])


def test_twist_bones_in_chain_inches_xyz_order():
    m = bvh.read(DATA / "twist_inches_xyz.bvh")
    assert rig(m, "elbow_left") == ["LeftForeArm"]  # not LeftArmRoll (in the chain) nor LeftForeArmTwist
    assert rig(m, "wrist_left") == ["LeftHand"] and rig(m, "shoulder_left") == ["LeftArm"]
    assert rig(m, "elbow_right") == ["RightForeArm"] and rig(m, "shoulder_right") == ["RightArm"]
    assert m.meta["units"] == "inch" and m.meta["fps"] == pytest.approx(120.0, abs=1e-3)
    inch = 0.0254
    assert m.joint("shoulder_left")[0] == pytest.approx(np.array([7.5, 60.0, 0.0]) * inch)
    # frame 1 left: LeftArmRoll twists 90 about x, so the elbow's Y=-90 bend points the forearm down (-y)
    assert m.joint("elbow_left")[1] == pytest.approx(np.array([18.5, 60.0, 0.0]) * inch)
    assert m.joint("wrist_left")[1] == pytest.approx(np.array([18.5, 51.0, 0.0]) * inch)
    # frame 1 right: RightArm X=90 Y=90 composed as Rx @ Ry: upper arm straight down
    assert m.joint("elbow_right")[1] == pytest.approx(np.array([-7.5, 49.0, 0.0]) * inch)
    assert m.joint("wrist_right")[1] == pytest.approx(np.array([-7.5, 40.0, 0.0]) * inch)


def test_biped_scheme():
    m = bvh.read(DATA / "biped.bvh")
    assert rig(m, "shoulder_left") == ["Bip01 L UpperArm"] and rig(m, "elbow_left") == ["Bip01 L Forearm"]
    assert rig(m, "wrist_right") == ["Bip01 R Hand"] and rig(m, "hand_tip_left") == ["Bip01 L Finger2Nub/End Site"]
    assert rig(m, "thumb_left") == ["Bip01 L Finger0Nub/End Site"] and rig(m, "head") == ["Bip01 HeadNub"]
    assert rig(m, "ankle_left") == ["Bip01 L Foot"] and rig(m, "foot_left") == ["Bip01 L Toe0"]
    assert m.joint("wrist_left")[1] == pytest.approx([0.17, 1.18, 0.25])


def test_unreal_scheme_ik_bones_are_not_hands():
    m = bvh.read(DATA / "unreal_ik_zup.bvh")
    assert rig(m, "wrist_left") == ["hand_l"]  # not ik_hand_l, which hangs off the root
    assert rig(m, "elbow_left") == ["lowerarm_l"] and rig(m, "shoulder_left") == ["upperarm_l"]
    assert rig(m, "spine_shoulder") == ["clavicle_l", "clavicle_r"] and rig(m, "foot_right") == ["ball_r"]
    assert m.up_axis == "z" and m.meta["units"] == "cm"
    # frame 1: upper arm down (Y=-90), forearm forward to +y (Z=-90); the mannequin's left is -x
    assert m.joint("elbow_left")[1] == pytest.approx([-0.18, 0.0, 1.12])
    assert m.joint("wrist_left")[1] == pytest.approx([-0.18, 0.25, 1.12])


def test_cmu_asf_scheme():
    m = bvh.read(DATA / "cmu_asf.bvh")
    assert [rig(m, j)[0] for j in ("shoulder_left", "elbow_left", "wrist_left", "hand_left", "hand_tip_left")] == [
        "lhumerus", "lradius", "lwrist", "lhand", "lfingers/End Site"]
    assert [rig(m, j)[0] for j in ("hip_right", "knee_right", "ankle_right", "foot_right", "spine_base")] == [
        "rfemur", "rtibia", "rfoot", "rtoes", "hip"]
    assert m.meta["units"] == "inch"
    assert m.joint("wrist_left")[1] == pytest.approx(np.array([7.2, 39.0, 9.0]) * 0.0254)


@pytest.mark.parametrize("name, forward", [
    ("cmu_zxy", [0, 0, 1]), ("mixamo_prefix", [0, 0, 1]), ("cc_base_zup", [0, -1, 0]),
    ("twist_inches_xyz", [0, 0, 1]), ("biped", [0, 0, 1]), ("unreal_ik_zup", [0, 1, 0]), ("cmu_asf", [0, 0, 1]),
])
def test_rest_pose_body_frame_faces_the_toes(name, forward):
    m = bvh.read(DATA / f"{name}.bvh")
    _, frames = body_frames(m.joint("shoulder_left"), m.joint("shoulder_right"), m.joint("spine_base"),
                            m.joint("spine_shoulder"))
    assert frames[0, :, 0] == pytest.approx(forward, abs=1e-9)
    toes = m.joint("foot_left")[0] - m.joint("ankle_left")[0]
    assert toes @ frames[0, :, 0] > 0
    up = np.zeros(3)
    up["xyz".index(m.up_axis)] = 1.0
    assert frames[0, :, 2] == pytest.approx(up, abs=1e-9)


@pytest.mark.parametrize("name, side, body, twist", [
    ("mixamorig:LeftForeArm", "left", "forearm", False),
    ("mixamorig1:RightHandIndex1", "right", "handindex1", False),
    ("CC_Base_L_Upperarm", "left", "upperarm", False),
    ("CC_Base_R_ForearmTwist01", "right", "forearmtwist01", True),
    ("Bip01 L UpperArm", "left", "upperarm", False),
    ("Bip01 R ForeTwist", "right", "foretwist", True),
    ("LeftForeArmRoll", "left", "forearmroll", True),
    ("lhumerus", "left", "humerus", False),
    ("rradius", "right", "radius", False),
    ("lowerback", None, "lowerback", False),
    ("lShldr", "left", "shldr", False),
    ("upperarm_twist_01_l", "left", "upperarmtwist01", True),
    ("DEF-forearm.L.001", "left", "forearm001", False),
    ("HandTipRight", "right", "handtip", False),
    ("Hips", None, "hips", False),
])
def test_rig_name_split(name, side, body, twist):
    info = bvh.RigName.of(name)
    assert (info.side, info.body, info.helper) == (side, body, twist)


def _chain_text(names: list[str], channels: str = "Zrotation Xrotation Yrotation") -> str:
    """A root plus a spine and two arms with the given 9 joint names (chest, L clav/arm/fore/hand, R ...)."""
    chest, *arms = names
    lines = ["HIERARCHY", "ROOT Hips", "{", "OFFSET 0 0 0",
             "CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation",
             f"JOINT {chest}", "{", "OFFSET 0 40 0", f"CHANNELS 3 {channels}"]
    for s, side in ((1, arms[:4]), (-1, arms[4:])):
        for k, (name, off) in enumerate(zip(side, (3, 15, 30, 25))):
            lines += [f"JOINT {name}", "{", f"OFFSET {s * off} 0 0", f"CHANNELS 3 {channels}"]
        lines += ["End Site", "{", f"OFFSET {s * 18} 0 0", "}"] + ["}"] * 4
    lines += ["}", "}", "MOTION", "Frames: 2", "Frame Time: 0.04",
              " ".join(["0"] * 33), " ".join(["0"] * 33)]
    return "\n".join(lines) + "\n"


def test_hand_is_the_knuckle_past_a_metacarpal(tmp_path):
    # the left middle finger's first bone renamed a palm bone, as Perception Neuron and HumanIK rigs have
    text = (DATA / "mixamo_prefix.bvh").read_text()
    text = text.replace("mixamorig:LeftHandMiddle1", "mixamorig:LeftInHandMiddle")
    text = text.replace("mixamorig:LeftHandMiddle2", "mixamorig:LeftHandMiddle1")
    path = tmp_path / "metacarpal.bvh"
    path.write_text(text)
    m = bvh.read(path)
    assert rig(m, "hand_left") == ["mixamorig:LeftHandMiddle1"]
    assert rig(m, "hand_tip_left") == ["mixamorig:LeftHandMiddle1/End Site"]
    assert rig(m, "hand_right") == ["mixamorig:RightHandMiddle1"]


def test_explicit_mapping_for_unknown_names(tmp_path):
    names = ["Torso", "A1", "A2", "A3", "A4", "B1", "B2", "B3", "B4"]
    path = tmp_path / "odd.bvh"
    path.write_text(_chain_text(names))
    with pytest.raises(InputError) as err:
        bvh.read(path)
    message = str(err.value)
    assert str(path) in message and "shoulder_left" in message and "wrist_right" in message
    assert "A2" in message and "mapping" in message
    mapping = {"A2": "shoulder_left", "A3": "elbow_left", "A4": "wrist_left",
               "B2": "shoulder_right", "B3": "elbow_right", "B4": "wrist_right", "A1": "spine_shoulder",
               "B1": "spine_shoulder", "A4/End Site": "hand_tip_left"}
    m = bvh.read(path, mapping=mapping, scale=0.01)
    assert rig(m, "spine_shoulder") == ["A1", "B1"]
    assert m.joint("spine_shoulder")[0] == pytest.approx([0.0, 0.4, 0.0])
    assert m.joint("wrist_left")[0] == pytest.approx([0.73, 0.4, 0.0])
    assert m.joint("hand_tip_left")[0] == pytest.approx([0.91, 0.4, 0.0])
    assert m.meta["units"] == "given" and m.meta["explicit_mapping"] == mapping


def test_explicit_mapping_overrides_the_rules():
    m = bvh.read(DATA / "mixamo_prefix.bvh", mapping={"mixamorig:LeftShoulder": "shoulder_left"})
    assert rig(m, "shoulder_left") == ["mixamorig:LeftShoulder"]
    assert rig(m, "elbow_left") == ["mixamorig:LeftForeArm"]
    # the left clavicle is now the shoulder joint, so there is no clavicle pair to put spine_shoulder between
    assert "spine_shoulder" not in m.joints


def test_mapping_the_root_elsewhere_keeps_the_up_axis():
    m = bvh.read(DATA / "cc_base_zup.bvh", mapping={"CC_Base_Hip": "spine_mid"})
    assert "spine_base" not in m.joints and rig(m, "spine_mid") == ["CC_Base_Hip"]
    assert m.up_axis == "z"


@pytest.mark.parametrize("mapping, words", [
    ({"NoSuchBone": "elbow_left"}, ["NoSuchBone", "mapping"]),
    ({"LeftElbow": "funny_bone"}, ["funny_bone", "canonical"]),
])
def test_bad_mapping(mapping, words):
    with pytest.raises(InputError) as err:
        bvh.read(DATA / "cmu_zxy.bvh", mapping=mapping)
    assert all(w in str(err.value) for w in words)


@pytest.mark.parametrize("factor, unit", [(1.0, "cm"), (10.0, "mm"), (0.01, "m"), (1 / 2.54, "inch"),
                                          (0.45 / 2.54, "cmu")])
def test_units_guessed_from_the_skeleton(tmp_path, factor, unit):
    """The same skeleton written in other units reads back in the same metres."""
    head, _, motion = GOOD.partition("MOTION")
    head = re.sub(r"OFFSET (\S+) (\S+) (\S+)",
                  lambda m: "OFFSET " + " ".join(f"{float(v) * factor:.6f}" for v in m.groups()), head)
    rows = ("MOTION" + motion).splitlines()
    for k in range(3, len(rows)):
        values = rows[k].split()
        rows[k] = " ".join([f"{float(v) * factor:.6f}" for v in values[:3]] + values[3:])
    path = tmp_path / f"{unit}.bvh"
    path.write_text(head + "\n".join(rows) + "\n")
    m = bvh.read(path)
    assert m.meta["units"] == unit
    assert m.joint("wrist_left")[1] == pytest.approx([0.18, 1.13, 0.25], abs=1e-5)


def test_scale_override_and_bad_scale():
    m = bvh.read(DATA / "cmu_zxy.bvh", scale=1.0)
    assert m.joint("shoulder_left")[0] == pytest.approx([18.0, 143.0, 0.0])
    with pytest.raises(InputError, match="scale"):
        bvh.read(DATA / "cmu_zxy.bvh", scale=-1.0)
    with pytest.raises(InputError, match="scale"):
        bvh.read(DATA / "cmu_zxy.bvh", scale="big")
    assert bvh.read(DATA / "cmu_zxy.bvh", scale="0.01").meta["scale"] == 0.01


def test_mapping_as_text_option():
    m = bvh.read(DATA / "mixamo_prefix.bvh", mapping="mixamorig:LeftShoulder=shoulder_left")
    assert rig(m, "shoulder_left") == ["mixamorig:LeftShoulder"]


def test_mapping_from_text():
    assert bvh.mapping_from_text("LeftArm=shoulder_left, Bip01 L Hand=wrist_left") == {
        "LeftArm": "shoulder_left", "Bip01 L Hand": "wrist_left"}
    with pytest.raises(InputError):
        bvh.mapping_from_text("LeftArm")


# ---------------------------------------------------------------------------------------------------
# Forward kinematics against an independent rotation library


@settings(max_examples=40, deadline=None)
@given(orders=st.lists(st.permutations("XYZ"), min_size=3, max_size=3),
       angles=st.lists(st.floats(-180, 180), min_size=9, max_size=9))
def test_fk_matches_intrinsic_euler(orders, angles):
    """Each joint's rotation is the intrinsic Euler rotation in its CHANNELS order (scipy upper-case)."""
    offsets = [(0.0, 10.0, 0.0), (20.0, 0.0, 0.0), (0.0, 0.0, 15.0)]
    lines, expected_r, position = ["HIERARCHY"], np.eye(3), np.zeros(3)
    for k, (order, off) in enumerate(zip(orders, offsets)):
        chans = " ".join(f"{a}rotation" for a in order)
        lines += [f"{'ROOT' if k == 0 else 'JOINT'} J{k}", "{", "OFFSET %g %g %g" % off,
                  f"CHANNELS 3 {chans}"]
        position = position + expected_r @ np.array(off)
        expected_r = expected_r @ Rotation.from_euler("".join(order), angles[3 * k:3 * k + 3],
                                                      degrees=True).as_matrix()
    tip = position + expected_r @ np.array([5.0, 0.0, 0.0])
    lines += ["End Site", "{", "OFFSET 5 0 0", "}"] + ["}"] * 3
    lines += ["MOTION", "Frames: 1", "Frame Time: 0.01", " ".join(repr(a) for a in angles)]
    parsed = bvh.parse("\n".join(lines))
    got = bvh.forward_kinematics(parsed.skeleton, parsed.frames)
    assert got[0, 2] == pytest.approx(position, abs=1e-9)
    assert got[0, 3] == pytest.approx(tip, abs=1e-9)


def test_fk_subset_equals_full():
    parsed = bvh.parse((DATA / "cc_base_zup.bvh").read_text())
    full = bvh.forward_kinematics(parsed.skeleton, parsed.frames)
    some = [5, 2, 17]
    assert np.allclose(bvh.forward_kinematics(parsed.skeleton, parsed.frames, some), full[:, some])


def test_non_root_position_channels_replace_offset():
    text = """HIERARCHY
ROOT Hips
{
 OFFSET 0 0 0
 CHANNELS 6 Xposition Yposition Zposition Yrotation Xrotation Zrotation
 JOINT Slide
 {
  OFFSET 1 2 3
  CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation
  End Site
  {
   OFFSET 1 0 0
  }
 }
}
MOTION
Frames: 2
Frame Time: 0.0333333
0 0 0 0 0 0  1 2 3 0 0 0
5 0 0 90 0 0  4 0 0 0 0 0
"""
    parsed = bvh.parse(text)
    pos = bvh.forward_kinematics(parsed.skeleton, parsed.frames)
    assert pos[0, 1] == pytest.approx([1, 2, 3]) and pos[0, 2] == pytest.approx([2, 2, 3])
    # root at (5,0,0) turned 90 about y: the joint's own (4,0,0) maps to (0,0,-4)
    assert pos[1, 1] == pytest.approx([5, 0, -4]) and pos[1, 2] == pytest.approx([5, 0, -5])


# ---------------------------------------------------------------------------------------------------
# Malformed files: InputError naming the file and the line


GOOD = (DATA / "cmu_zxy.bvh").read_text()


def _line_of(text: str, needle: str, nth: int = 0) -> int:
    """1-based line number of the nth line containing needle."""
    hits = [k + 1 for k, line in enumerate(text.splitlines()) if needle in line]
    return hits[nth]


def _error(tmp_path, text: str) -> str:
    path = tmp_path / "bad.bvh"
    path.write_text(text)
    with pytest.raises(InputError) as err:
        bvh.read(path)
    assert str(err.value).startswith(str(path))
    return str(err.value)


def test_error_no_hierarchy(tmp_path):
    assert "HIERARCHY" in _error(tmp_path, GOOD.replace("HIERARCHY\n", "", 1))
    assert "empty" in _error(tmp_path, "\n\n")


def test_error_no_motion(tmp_path):
    message = _error(tmp_path, GOOD[:GOOD.index("MOTION")])
    assert "no MOTION section" in message


def test_error_unknown_channel(tmp_path):
    text = GOOD.replace("CHANNELS 3 Zrotation Xrotation Yrotation", "CHANNELS 3 Zrotation Wrotation Yrotation", 1)
    message = _error(tmp_path, text)
    assert "Wrotation" in message and f"line {_line_of(text, 'Wrotation')}" in message


def test_error_channel_count(tmp_path):
    text = GOOD.replace("CHANNELS 3 Zrotation Xrotation Yrotation", "CHANNELS 4 Zrotation Xrotation Yrotation", 1)
    assert "CHANNELS says 4 but lists 3" in _error(tmp_path, text)


def test_error_truncated_frame_line(tmp_path):
    lines = GOOD.splitlines()
    lines[-1] = " ".join(lines[-1].split()[:-7])
    message = _error(tmp_path, "\n".join(lines))
    assert f"line {len(lines)}" in message and "53 values, expected 60" in message and "truncated" in message


def test_error_missing_frames(tmp_path):
    lines = GOOD.splitlines()[:-2]
    message = _error(tmp_path, "\n".join(lines) + "\n")
    assert "Frames says 4 but the file has 2 frame lines" in message
    assert f"line {_line_of(GOOD, 'Frames:')}" in message


def test_error_extra_frames(tmp_path):
    text = GOOD.replace("Frames: 4", "Frames: 3")
    message = _error(tmp_path, text)
    assert "Frames says 3 but the file has 4" in message and f"line {len(text.splitlines())}" in message


@pytest.mark.parametrize("value, words", [("abc", "not a number: 'abc'"), ("nan", "nan"), ("inf", "inf")])
def test_error_bad_frame_value(tmp_path, value, words):
    lines = GOOD.splitlines()
    row = lines[-2].split()
    row[5] = value
    lines[-2] = " ".join(row)
    message = _error(tmp_path, "\n".join(lines))
    assert words in message and f"line {len(lines) - 1}" in message


def test_error_bad_offset(tmp_path):
    text = GOOD.replace("OFFSET 0.0000 -45.0000 0.0000", "OFFSET 0.0000 -4x5 0.0000", 1)
    message = _error(tmp_path, text)
    assert "OFFSET" in message and f"line {_line_of(text, '-4x5')}" in message


def test_error_unbalanced_braces(tmp_path):
    lines = GOOD.splitlines()
    motion = lines.index("MOTION")
    missing = lines[:motion - 1] + lines[motion:]  # drop the root's closing brace
    message = _error(tmp_path, "\n".join(missing))
    assert "unbalanced braces" in message and "Hips" in message and f"line {motion}" in message
    extra = lines[:motion] + ["}"] + lines[motion:]
    message = _error(tmp_path, "\n".join(extra))
    assert "unbalanced braces" in message and f"line {motion + 1}" in message


def test_error_bad_frame_time(tmp_path):
    assert "Frame Time must be positive" in _error(tmp_path, GOOD.replace("Frame Time: 0.033333", "Frame Time: 0"))
    assert "Frames: <count>" in _error(tmp_path, GOOD.replace("Frames: 4", "Frames: four"))


def test_error_rig_without_arms(tmp_path):
    text = _chain_text(["Chest", "LeftCollar", "LeftShoulder", "LeftElbow", "LeftWrist",
                        "Thing1", "Thing2", "Thing3", "Thing4"])
    message = _error(tmp_path, text)
    assert "shoulder_right, elbow_right, wrist_right" in message and "shoulder_left" not in message
    assert "Thing2" in message and "mapping" in message


def test_rig_without_hands_uses_the_forearm_end_site(tmp_path):
    text = _chain_text(["Chest", "LeftCollar", "LeftUpArm", "LeftLowArmBone", "LeftForeArm",
                        "RightCollar", "RightUpArm", "RightLowArmBone", "RightForeArm"])
    path = tmp_path / "nohands.bvh"
    path.write_text("\ufeff" + text.replace("\n", "\r\n"))  # a byte-order mark and Windows line ends too
    m = bvh.read(path)
    assert rig(m, "wrist_left") == ["LeftForeArm/End Site"] and rig(m, "elbow_left") == ["LeftForeArm"]
    assert rig(m, "shoulder_left") == ["LeftLowArmBone"]
    assert m.joint("wrist_right")[0] == pytest.approx([-0.91, 0.4, 0.0])


# ---------------------------------------------------------------------------------------------------
# The command line


def test_cli_encode_real_bvh(shared_data, capsys):
    from retarget.cli import main

    assert main(["encode", str(shared_data / REAL)]) == 0
    score = json.loads(capsys.readouterr().out)
    assert score["format"] == "retarget.score"
    assert score["parts"]["left_upper_arm"] and score["parts"]["right_forearm"]


def test_cli_encode_with_joint_map_and_bad_bvh(tmp_path, capsys):
    from retarget.cli import main

    names = ["Torso", "A1", "A2", "A3", "A4", "B1", "B2", "B3", "B4"]
    capture = tmp_path / "odd.bvh"
    capture.write_text(_chain_text(names))
    assert main(["encode", str(capture)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("retarget: error: ") and "--joint-map" in err[0]
    joint_map = tmp_path / "map.json"
    joint_map.write_text(json.dumps({"A2": "shoulder_left", "A3": "elbow_left", "A4": "wrist_left",
                                     "B2": "shoulder_right", "B3": "elbow_right", "B4": "wrist_right",
                                     "A1": "spine_shoulder", "B1": "spine_shoulder"}))
    out = tmp_path / "score.json"
    assert main(["encode", str(capture), "--joint-map", str(joint_map), "-o", str(out)]) == 0
    assert json.loads(out.read_text())["format"] == "retarget.score"
    capture.write_text(GOOD.replace("Zrotation", "Qrotation", 1))
    assert main(["encode", str(capture), "-o", str(tmp_path / "never.json")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "Qrotation" in err[0] and "line 5" in err[0]
    assert not (tmp_path / "never.json").exists()


def test_cli_scale_option(shared_data, tmp_path, capsys):
    """--scale gives the BVH's units explicitly: inches here, as the reader guesses; refused for Kinect CSV."""
    from retarget.cli import main

    bvh_file = shared_data / "bvh" / "AV_8Walk_Meredith_HVHA_Rep1.bvh"
    assert main(["encode", str(bvh_file), "-o", str(tmp_path / "guessed.json")]) == 0
    assert main(["encode", str(bvh_file), "--scale", "0.0254", "-o", str(tmp_path / "inch.json")]) == 0
    assert (tmp_path / "guessed.json").read_text() == (tmp_path / "inch.json").read_text()
    inch, cm = bvh.read(bvh_file, scale=0.0254), bvh.read(bvh_file, scale=0.01)
    assert np.allclose(cm.positions * 2.54, inch.positions)
    capsys.readouterr()
    csv_file = shared_data / "labanotationsuite" / "kinect" / "Ges01_wavehand.csv"
    assert main(["encode", str(csv_file), "--scale", "1"]) == 2
    assert "--scale applies to BVH captures only" in capsys.readouterr().err
