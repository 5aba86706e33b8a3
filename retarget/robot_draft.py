"""Draft a robot TOML from its URDF alone: the guesses a new user would otherwise make by hand.

    draft = draft_robot("example-robot-data:alex_description/urdf/alex_nub_hands.urdf")   # an editable dict
    text = draft_toml(draft)                                                             # TOML with comments

Why each guess is made the way it is (every guess is also written as a comment beside its key):
- Arms: the kinematic tree is cut into limbs where it branches; a limb is the serial run of one-DOF joints from
  a branch down to the next branch (the hand, where fingers split) or to a leaf, leaving out gripper and finger
  joints by name. Two limbs of equal joint count whose roots sit at the same height form a pair; the pair whose
  roots sit highest (with a reach of at least a quarter of the robot's height) are the arms, the rest legs,
  fingers or wheels. A robot with no such pair gets its longest-reaching limb as one arm.
- Segments: along an arm, joint origins bunch at the shoulder, elbow and wrist. The elbow and wrist are the two
  split points that make three bunches with the longest gaps between them; the hand tip is the frame of the
  hand farthest from the wrist.
- Body frame: the link where the two arms branch (the chest). URDFs put z up (REP 103); left is the side of the
  arm whose name says left (else the +y side), forward = left x up, so the left arm is on +left by construction.
- Head: the limb off the chest (or its supports) reaching highest that is not an arm; the gaze is a new frame
  0.15 m (scaled by shoulder width) in front of the head link along its axis nearest the body's forward (along
  the body's forward itself where no axis is within 10 degrees, so the gaze is level at rest).
- Torso yaw: a vertical joint between the root and the chest that carries no leg.
- Rest: the arms hanging down (place low, a little outward), the gaze forward, solved by the decoder itself
  (retarget.decode.Decoder, so limits and self-collision hold).
- Limits: position and velocity come from the URDF at load time; acceleration and jerk are not in URDFs, so the
  draft writes retarget.limits' defaults in [defaults] and says so.

The dict has the keys of a robot TOML plus "_notes" (dotted key -> the comment on that guess), which draft_toml
writes as comments and RobotModel ignores.
"""

from __future__ import annotations

import logging
import math
import re
from pathlib import Path

import numpy as np
import pinocchio as pin

from .errors import RetargetError
from .limits import DEFAULT_ACCELERATION, DEFAULT_JERK, DEFAULT_VELOCITY
from .robot import ERD_PREFIX, RobotModel, _load_urdf, example_robot_data_dir, resolve_urdf

log = logging.getLogger(__name__)

# joints that are not arm joints whatever the tree says: grippers and fingers (a gripper with one joint is no branch)
NOT_ARM = re.compile(r"finger|gripper|thumb|knuckle|index|pinky|little|ring|claw|jaw|phalan|palm|grasp|hand$", re.I)
# limbs whose joints are named as legs are no arms (a quadruped's front legs sit high and come in pairs)
LEG = re.compile(r"hip|thigh|knee|calf|shin|ankle|foot|toe|leg", re.I)
GAZE_DISTANCE = 0.15   # m in front of the head link, for a shoulder width of 0.35 m (scaled with it)
GAZE_SNAP_DEG = 10.0   # a head-link axis this close to forward is taken as the face's axis
REST_OUTWARD_DEG = 10.0   # the hanging arms' tilt away from the body (still place low), to keep clear of the hips


def _side_of(name: str) -> str | None:
    """'left' / 'right' where a joint or link name says so (left_, l_, _l_, LShoulder), else None."""
    low = name.lower()
    for side in ("left", "right"):
        if side in low or re.search(rf"(^|_){side[0]}(_|$)", low) or re.match(rf"^{side[0].upper()}[A-Z]", name):
            return side
    return None


class _Tree:
    """The URDF's joint tree at its neutral pose: joint origins, children, frames per joint."""

    def __init__(self, model: pin.Model) -> None:
        self.model = model
        self.data = model.createData()
        self.q0 = pin.neutral(model)
        pin.framesForwardKinematics(model, self.data, self.q0)
        self.children: dict[int, list[int]] = {j: [] for j in range(model.njoints)}
        for j in range(1, model.njoints):
            self.children[int(model.parents[j])].append(j)
        self.frames_of: dict[int, list[int]] = {j: [] for j in range(model.njoints)}
        for i, f in enumerate(model.frames):
            self.frames_of[f.parentJoint].append(i)
        z = [self.data.oMf[i].translation[2] for i in range(len(model.frames))]
        self.height = max(max(z) - min(z), 1e-3)

    def one_dof(self, j: int) -> bool:
        """A revolute (or continuous) one-DOF joint."""
        name = self.model.joints[j].shortname()
        return self.model.nqs[j] == 1 and self.model.nvs[j] == 1 and "Prismatic" not in name

    def pos(self, j: int) -> np.ndarray:
        """World origin of joint j at neutral."""
        return self.data.oMi[j].translation.copy()

    def subtree(self, j: int) -> list[int]:
        """j and every joint below it."""
        out, todo = [], [j]
        while todo:
            k = todo.pop()
            out.append(k)
            todo += self.children[k]
        return out

    def subtree_frames(self, j: int) -> list[int]:
        """Every frame carried by j or a joint below it."""
        return [f for k in self.subtree(j) for f in self.frames_of[k]]

    def serial(self, j: int) -> list[int]:
        """The serial run from j: follow the only child (gripper/finger joints do not count as children)."""
        run = [j]
        while True:
            kids = [k for k in self.children[run[-1]] if not NOT_ARM.search(self.model.names[k])]
            if len(kids) != 1:
                return run
            run.append(kids[0])

    def reach(self, j: int) -> float:
        """Farthest frame of j's subtree from j's origin."""
        p = self.pos(j)
        return max((float(np.linalg.norm(self.data.oMf[f].translation - p)) for f in self.subtree_frames(j)),
                   default=0.0)

    def body_frame(self, j: int) -> int:
        """The BODY frame (link) a joint moves, the first by index."""
        for f in self.frames_of[j]:
            if self.model.frames[f].type == pin.FrameType.BODY:
                return f
        return self.frames_of[j][0]


def _limbs(tree: _Tree) -> list[list[int]]:
    """Candidate limbs: the serial runs starting at each child of a branching joint (or of the root)."""
    out = []
    for parent, kids in tree.children.items():
        kids = [k for k in kids if not NOT_ARM.search(tree.model.names[k])]
        if len(kids) < 2 and parent != 0:
            continue
        for k in kids:
            run = [j for j in tree.serial(k) if tree.one_dof(j) and not NOT_ARM.search(tree.model.names[j])]
            if run:
                out.append(run)
    return out


def _find_arms(tree: _Tree) -> tuple[dict[str, list[int]], str]:
    """side -> arm joints (shoulder first), and a note on how they were found."""
    m = tree.model
    limbs = [run for run in _limbs(tree) if len(run) >= 3 and tree.reach(run[0]) >= 0.25 * tree.height
             and not any(LEG.search(m.names[j]) for j in run)]
    pairs = []
    for i, a in enumerate(limbs):
        for b in limbs[i + 1:]:
            pa, pb = tree.pos(a[0]), tree.pos(b[0])
            if (len(a) == len(b) and abs(pa[2] - pb[2]) < 0.05 * tree.height and np.linalg.norm(pa - pb) > 1e-3
                    and abs(tree.reach(a[0]) - tree.reach(b[0])) < 0.2 * max(tree.reach(a[0]), 1e-6)):
                pairs.append((a, b))
    if not pairs:
        if not limbs:
            raise RetargetError("no arm found: no serial chain of three or more revolute joints reaching a quarter "
                                "of the robot's height")
        arm = max(limbs, key=lambda r: (len(r), tree.reach(r[0])))
        side = _side_of(m.names[arm[0]]) or ("left" if tree.pos(arm[0])[1] > 0 else "right")
        return {side: arm}, f"one arm only ({len(arm)} joints from {m.names[arm[0]]}); side from its name or y"
    a, b = max(pairs, key=lambda p: min(tree.pos(p[0][0])[2], tree.pos(p[1][0])[2]))
    sa, sb = _side_of(m.names[a[0]]), _side_of(m.names[b[0]])
    if sa and sb and sa != sb:
        how = "sides from the joint names"
        left, right = (a, b) if sa == "left" else (b, a)
    else:
        how = "sides from the URDF's +y (no left/right in the names)"
        left, right = (a, b) if tree.pos(a[0])[1] > tree.pos(b[0])[1] else (b, a)
    return {"left": left, "right": right}, (f"the highest pair of {len(a)}-joint limbs ({m.names[left[0]]}, "
                                            f"{m.names[right[0]]}); {how}")


def _split(tree: _Tree, arm: list[int]) -> tuple[int, int]:
    """Indices (elbow, wrist) into the arm's joints.

    The wrist is the first joint of the bunch at the arm's end (origins within 12 % of the arm's length of the
    last one); the elbow, among the joints between the shoulder's bunch and the wrist's, the one whose axis is
    most nearly perpendicular to both the shoulder->it and it->wrist lines (roll joints along the upper arm or
    forearm have their axis on one of those lines; a flexing elbow has it across both)."""
    pts = np.array([tree.pos(j) for j in arm])
    n = len(arm)
    length = float(np.sum(np.linalg.norm(np.diff(pts, axis=0), axis=1)))
    eps = 0.12 * length
    k = n - 1
    while k > 1 and np.linalg.norm(pts[k - 1] - pts[-1]) < eps:
        k -= 1
    s = 0
    while s + 1 < k and np.linalg.norm(pts[s + 1] - pts[0]) < eps:
        s += 1
    middle = list(range(s + 1, k))
    if not middle:
        return max(1, k - 1), k
    cum = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])

    def score(i: int) -> tuple[float, float]:
        axis = tree.data.oMi[arm[i]].rotation @ _joint_axis(tree.model, arm[i])
        lines = [pts[i] - pts[0], pts[k] - pts[i]]
        par = max((abs(axis @ v) / np.linalg.norm(v) for v in lines if np.linalg.norm(v) > 1e-6), default=0.0)
        return round(float(par), 1), abs(cum[i] - 0.5 * cum[k])

    central = [i for i in middle if 0.25 * cum[k] <= cum[i] <= 0.75 * cum[k]] or middle
    return min(central, key=score), k


def _shoulder(tree: _Tree, arm: list[int], elbow: int) -> int:
    """The shoulder's index: the last joint before the elbow that turns the upper arm (its axis across the line to
    the elbow) and sits well away from the elbow; joint 0 where none does (an offset first joint is skipped)."""
    pe = tree.pos(arm[elbow])
    full = np.linalg.norm(pe - tree.pos(arm[0]))
    for j in range(elbow - 1, -1, -1):
        v = pe - tree.pos(arm[j])
        axis = tree.data.oMi[arm[j]].rotation @ _joint_axis(tree.model, arm[j])
        if np.linalg.norm(v) > 0.6 * full and abs(axis @ v) / np.linalg.norm(v) < 0.5:
            return j
    return 0


def _arm_parts(tree: _Tree, side: str, arm: list[int]) -> tuple[dict[str, tuple[str, str]], str]:
    """The arm's three segments as link frames, and a note."""
    m = tree.model
    i, k = _split(tree, arm)
    s = _shoulder(tree, arm, i)
    wrist = tree.pos(arm[k])
    hand_frames = tree.subtree_frames(arm[-1])
    # the hand tip: the frame of the last arm joint's link or below it farthest from the wrist
    tip = max(hand_frames, key=lambda f: (np.linalg.norm(tree.data.oMf[f].translation - wrist),
                                          m.frames[f].type == pin.FrameType.BODY))
    shoulder, elbow, wr = (m.frames[tree.body_frame(j)].name for j in (arm[s], arm[i], arm[k]))
    parts = {f"{side}_upper_arm": (shoulder, elbow), f"{side}_forearm": (elbow, wr),
             f"{side}_hand": (wr, m.frames[tip].name)}
    if np.linalg.norm(tree.data.oMf[tip].translation - wrist) < 1e-3:
        del parts[f"{side}_hand"]
    return parts, (f"joint origins bunch at shoulder {m.names[arm[s]]}, elbow {m.names[arm[i]]}, wrist "
                   f"{m.names[arm[k]]}; hand tip: the hand's frame farthest from the wrist")


def _common_ancestor(tree: _Tree, a: int, b: int) -> int:
    """The last joint supporting both a and b."""
    sa, sb = list(tree.model.supports[a]), list(tree.model.supports[b])
    common = 0
    for x, y in zip(sa, sb):
        if x != y:
            break
        common = x
    return common


def _rounded(v: np.ndarray) -> list[float]:
    """A vector with entries within 1e-4 of 0 or +-1 snapped there (a frame's axis reads as [1.0, 0.0, 0.0])."""
    v = np.asarray(v, dtype=float)
    v = np.where(np.abs(v) < 1e-4, 0.0, v)
    v = np.where(np.abs(np.abs(v) - 1.0) < 1e-4, np.sign(v), v)
    return [float(x) + 0.0 for x in v]


def _axes_in(rotation: np.ndarray, forward_w: np.ndarray, left_w: np.ndarray) -> tuple[list[float], list[float]]:
    """forward and left in a frame's own axes, snapped, and left made exactly orthogonal to forward."""
    f = np.array(_rounded(rotation.T @ forward_w))
    f = f / np.linalg.norm(f)
    lft = np.array(_rounded(rotation.T @ left_w))
    lft = lft - (lft @ f) * f
    return _rounded(f), _rounded(lft / np.linalg.norm(lft))


def _urdf_spec(urdf: Path, out_dir: Path | None) -> str:
    """How the TOML names its URDF: example-robot-data:<path> where it is from there, else relative to the TOML."""
    try:
        rel = urdf.resolve().relative_to(example_robot_data_dir().resolve())
        return ERD_PREFIX + rel.as_posix()
    except (RetargetError, ValueError):
        pass
    if out_dir is not None:
        try:
            return Path(urdf.resolve()).relative_to(out_dir.resolve()).as_posix()
        except ValueError:
            pass
    return str(urdf.resolve())


def draft_robot(urdf: str | Path, *, name: str | None = None, out: str | Path | None = None,
                solve_rest: bool = True) -> dict:
    """A robot TOML's content guessed from a URDF (see the module docstring), with "_notes" on every guess.

    `out`: where the TOML will be written (its URDF is then named relative to it); solve_rest=False leaves the
    rest pose at the URDF's zero (faster; the rest is then not a guess)."""
    path = resolve_urdf(str(urdf))
    model, _ = _load_urdf(str(path))
    tree = _Tree(model)
    notes: dict[str, str] = {}
    arms, how = _find_arms(tree)
    notes["parts"] = f"arms: {how}"
    parts: dict[str, tuple[str, str]] = {}
    for side, arm in arms.items():
        got, note = _arm_parts(tree, side, arm)
        parts.update(got)
        for p in got:
            notes[f"parts.{p}"] = note
    # chest: where the arms branch (one arm: the joint its shoulder hangs from)
    ends = [a[0] for a in arms.values()]
    chest = (_common_ancestor(tree, ends[0], ends[1]) if len(ends) == 2 else int(model.parents[ends[0]]))
    body_link = tree.body_frame(chest) if chest > 0 else next(i for i, f in enumerate(model.frames)
                                                             if f.type == pin.FrameType.BODY)
    body_name = model.frames[body_link].name
    r_body = tree.data.oMf[body_link].rotation
    up = np.array([0.0, 0.0, 1.0])
    if len(arms) == 2:
        lateral = tree.pos(arms["left"][0]) - tree.pos(arms["right"][0])
    else:
        side, arm = next(iter(arms.items()))
        lateral = (tree.pos(arm[0]) - tree.data.oMf[body_link].translation) * (1 if side == "left" else -1)
        if np.linalg.norm(lateral - (lateral @ up) * up) < 1e-3:
            lateral = np.array([0.0, 1.0, 0.0])
    lateral = lateral - (lateral @ up) * up
    width = float(np.linalg.norm(lateral)) if len(arms) == 2 else 0.35
    left_w = lateral / np.linalg.norm(lateral)
    forward_w = np.cross(left_w, up)
    # snap to the URDF's x/y where the geometry is within a few degrees of it (a shoulder a little ahead)
    for axis in (np.array([1.0, 0.0, 0.0]), np.array([-1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0]),
                 np.array([0.0, -1.0, 0.0])):
        if forward_w @ axis > math.cos(math.radians(8.0)):
            forward_w = axis
            left_w = np.cross(up, forward_w)
    forward_b, left_b = _axes_in(r_body, forward_w, left_w)
    notes["body_frame"] = "the link where the arms branch (the chest)"
    notes["forward"] = ("left x up, in body_frame's axes: URDF z is up (REP 103), left is from the right shoulder "
                        "to the left one; forward is then out of the chest for a robot whose left arm is on its left")
    notes["left"] = "from the right shoulder to the left one, in body_frame's axes"

    # head: the highest-reaching limb off the chest or its supports that is not an arm
    arm_joints = {j for a in arms.values() for j in a}
    leg_free_support = set(model.supports[chest])
    head: list[int] = []
    best = -np.inf
    for parent in leg_free_support:
        for k in tree.children[parent]:
            if k in arm_joints or k in leg_free_support or NOT_ARM.search(model.names[k]):
                continue
            run = [j for j in tree.serial(k) if tree.one_dof(j)]
            if not run or len(run) > 4:
                continue
            top = max(tree.data.oMf[f].translation[2] for f in tree.subtree_frames(k))
            shoulders = max(tree.pos(a[0])[2] for a in arms.values())
            if top > shoulders and top > best:
                best, head = top, run
    joints = [model.names[j] for a in arms.values() for j in a]
    frames: dict = {}
    if head:
        head_link = tree.body_frame(head[-1])
        r_head = tree.data.oMf[head_link].rotation
        axes = [s * r_head[:, i] for i in range(3) for s in (1.0, -1.0)]
        best_axis = max(range(6), key=lambda i: axes[i] @ forward_w)
        local = np.zeros(3)
        local[best_axis // 2] = 1.0 if best_axis % 2 == 0 else -1.0
        angle = math.degrees(math.acos(float(np.clip(axes[best_axis] @ forward_w, -1, 1))))
        if angle > GAZE_SNAP_DEG:
            local = r_head.T @ forward_w
            notes["frames.gaze"] = (f"no head-link axis within {GAZE_SNAP_DEG:g} deg of forward (nearest "
                                    f"{angle:.0f} deg): the gaze is along the body's forward at rest")
        else:
            notes["frames.gaze"] = f"in front of the face along the head link's axis {_rounded(local)}"
        distance = round(GAZE_DISTANCE * max(width, 0.05) / 0.35, 3)
        frames["gaze"] = {"parent": model.frames[head_link].name, "xyz": _rounded(local * distance)}
        parts["head"] = (model.frames[head_link].name, "gaze")
        notes["parts.head"] = (f"the head: the limb off the chest reaching highest ({', '.join(model.names[j] for j in head)}); "
                               "its segment is the gaze")
        joints += [model.names[j] for j in head]
    torso_yaw = None
    for j in model.supports[chest]:
        if j == 0 or not tree.one_dof(j):
            continue
        axis_w = tree.data.oMi[j].rotation @ _joint_axis(model, j)
        carries_leg = any(k not in model.supports[chest] and k not in tree.subtree(chest)
                          and tree.reach(k) > 0.25 * tree.height for k in tree.children[j])
        if abs(axis_w @ up) > 0.9 and not carries_leg:
            torso_yaw = model.names[j]
    if torso_yaw:
        joints.insert(0, torso_yaw)
        notes["torso_yaw"] = "a vertical joint below the chest that carries no leg"
    notes["joints"] = "the arms', the head's and the torso yaw's one-DOF joints (no gripper, finger or leg joints)"
    urdf_spec = _urdf_spec(path, Path(out).parent if out is not None else None)
    cfg: dict = {"name": name or Path(out).stem if out else (name or path.stem),
                 "description": f"drafted by `retarget robots new` from {path.name}; check with `retarget robots check`",
                 "urdf": urdf_spec, "body_frame": body_name, "forward": forward_b, "left": left_b}
    if torso_yaw:
        cfg["torso_yaw"] = torso_yaw
    cfg["joints"] = joints
    cfg["defaults"] = {"acceleration": DEFAULT_ACCELERATION, "jerk": DEFAULT_JERK}
    notes["defaults"] = ("acceleration and jerk are not in a URDF: retarget's built-in defaults, stated here; put the "
                         "maker's figures in. Position and velocity limits are read from the URDF "
                         f"(velocity {DEFAULT_VELOCITY:g} rad/s where it gives none)")
    cfg["frames"] = frames
    cfg["parts"] = {p: {"from": a, "to": b} for p, (a, b) in parts.items()}
    cfg["rest"] = {}
    cfg["_notes"] = notes
    if solve_rest:
        cfg["rest"] = _solve_rest(cfg, path)
        notes["rest"] = ("the arms hanging down a little outward (place low) and the gaze forward, solved by the "
                         "decoder from the URDF's zero pose; joints left out stay at zero")
    return cfg


def _joint_axis(model: pin.Model, j: int) -> np.ndarray:
    """A one-DOF joint's axis in its own frame."""
    name = model.joints[j].shortname()
    for suffix, axis in (("RX", (1.0, 0, 0)), ("RY", (0, 1.0, 0)), ("RZ", (0, 0, 1.0))):
        if name.endswith(suffix):
            return np.array(axis)
    try:
        return np.asarray(model.joints[j].extract().axis, dtype=float)
    except AttributeError:
        return np.zeros(3)


def model_of(cfg: dict, where: str | Path = "<draft>") -> RobotModel:
    """The RobotModel of a (draft) config dict, with its URDF resolved relative to `where`'s folder."""
    clean = {k: v for k, v in cfg.items() if not k.startswith("_")}
    return RobotModel.from_config(clean, Path(where))


def _solve_rest(cfg: dict, urdf: Path) -> dict[str, float]:
    """Rest angles: arms hanging (place low, tilted outward by REST_OUTWARD_DEG), gaze forward, by the decoder."""
    from .decode import Decoder   # decode sits above robot; the draft uses the decoder as a user would
    from .notation import Symbol

    robot = model_of({**cfg, "urdf": str(Path(urdf).resolve())}, urdf)   # absolute: not re-resolved against `where`
    t = math.radians(REST_OUTWARD_DEG)
    targets, cells = {}, {}
    for side, sign in (("left", 1.0), ("right", -1.0)):
        for seg in ("upper_arm", "forearm", "hand"):
            part = f"{side}_{seg}"
            if part in robot.parts:
                targets[part] = np.array([0.0, sign * math.sin(t), -math.cos(t)])
                if seg != "hand":
                    cells[part] = Symbol("place", "low")
    if "head" in robot.parts:
        targets["head"] = np.array([1.0, 0.0, 0.0])
    try:
        decoder = Decoder(robot, seed_samples=20_000, rest_weight=0.02)
    except RuntimeError as exc:   # coal cannot hull some meshes: solve without self-collision rather than not at all
        log.warning("%s: self-collision left out of the rest solve (%s)", urdf, str(exc).splitlines()[-1])
        decoder = Decoder(robot, seed_samples=20_000, rest_weight=0.02, collision=False)
    sol = decoder.solve(targets, robot.rest, cells=cells)
    return {n: round(float(v), 4) for n, v in zip(robot.joint_names, sol.q) if abs(v) > 5e-5}


def _toml_value(v) -> str:
    """One TOML value (strings, numbers, booleans, lists of them)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, (int, float)):
        return repr(float(v)) if isinstance(v, float) else str(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def _toml_key(key: str) -> str:
    """A TOML key: bare where TOML allows it (letters, digits, _ and -), else quoted (a joint named `joint_0.0`
    would otherwise read as a nested table)."""
    return key if re.fullmatch(r"[A-Za-z0-9_-]+", key) else _toml_value(key)


def draft_toml(cfg: dict) -> str:
    """TOML text of a draft (or any flat robot config), each guess's note as a comment above its key or table."""
    notes = cfg.get("_notes", {})
    lines = ["# Drafted from the URDF alone: every guess says why in a comment. Run `retarget robots check` on it."]

    def comment(key: str) -> None:
        if key in notes:
            lines.append(f"# {notes[key]}")

    tables = []
    for key, value in cfg.items():
        if key.startswith("_"):
            continue
        if isinstance(value, dict):
            tables.append((key, value))
            continue
        comment(key)
        if key == "joints":
            lines.append("joints = [\n" + "".join(f"  {_toml_value(j)},\n" for j in value) + "]")
        else:
            lines.append(f"{_toml_key(key)} = {_toml_value(value)}")
    for key, value in tables:
        nested = {k: v for k, v in value.items() if isinstance(v, dict)}
        flat = {k: v for k, v in value.items() if not isinstance(v, dict)}
        if flat or not nested:
            lines.append("")
            comment(key)
            lines.append(f"[{_toml_key(key)}]")
            lines += [f"{_toml_key(k)} = {_toml_value(v)}" for k, v in flat.items()]
        for sub, inner in nested.items():
            lines.append("")
            comment(f"{key}.{sub}")
            lines.append(f"[{_toml_key(key)}.{_toml_key(sub)}]")
            lines += [f"{_toml_key(k)} = {_toml_value(v)}" for k, v in inner.items()]
    return "\n".join(lines) + "\n"


__all__ = ["draft_robot", "draft_toml", "model_of"]
