"""The decoder: a QP on the robot's Pinocchio model turns a Score's states into key poses."""

from __future__ import annotations

import json
import logging
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin
import qpsolvers

from .errors import InputError, RetargetError
from .io.atomic import atomic_write_text
from .notation import SEGMENTS, Score, Symbol, angle_deg
from .robot import RobotModel

log = logging.getLogger(__name__)

# Preferred QP solvers, fastest first on the decode benchmark (problems/decode_bench.py); the first installed wins.
SOLVER_PREFERENCE = ("daqp", "quadprog", "proxqp", "clarabel", "osqp")
# A part the score lacks follows its neighbour (concatenation): hand -> forearm -> upper arm.
NEIGHBOUR = {"right_hand": "right_forearm", "left_hand": "left_forearm",
             "right_forearm": "right_upper_arm", "left_forearm": "left_upper_arm"}
LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


@dataclass
class KeyPoses:
    """Joint configurations at the score's key times.

    q: [K, n] radians over joint_names; parts[k]: part -> {"target": [dir, lvl], "achieved": [dir, lvl],
    "error_deg": float} for key pose k (the KEYPOSES.json layout of the CLI).
    """

    robot: str
    joint_names: list[str]
    times: np.ndarray
    q: np.ndarray
    parts: list[dict] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.times = np.asarray(self.times, dtype=float)
        self.q = np.asarray(self.q, dtype=float).reshape(len(self.times), len(self.joint_names))
        if not self.parts:
            self.parts = [{} for _ in self.times]

    def to_json(self) -> str:
        """KEYPOSES.json text."""
        return json.dumps({
            "robot": self.robot, "joint_names": self.joint_names,
            "keyposes": [{"time": float(t), "q": [float(v) for v in q], "parts": p}
                         for t, q, p in zip(self.times, self.q, self.parts)],
        }, indent=1)

    def save(self, path: str | Path) -> None:
        """Write KEYPOSES.json atomically."""
        atomic_write_text(path, self.to_json())

    @classmethod
    def load(cls, path: str | Path) -> "KeyPoses":
        """Read KEYPOSES.json, with a clear error naming the field that is wrong."""
        try:
            data = json.loads(Path(path).read_text(encoding="utf-8"))
        except FileNotFoundError:
            raise InputError("no such file", path=path) from None
        except json.JSONDecodeError as exc:
            raise InputError(f"not valid JSON ({exc.msg})", path=path, line=exc.lineno) from None
        try:
            names = [str(n) for n in data["joint_names"]]
            poses = data["keyposes"]
            times = [float(p["time"]) for p in poses]
            q = [[float(v) for v in p["q"]] for p in poses]
            parts = [dict(p.get("parts", {})) for p in poses]
            robot = str(data["robot"])
        except (KeyError, TypeError, ValueError) as exc:
            raise InputError(f"not a key-poses file (bad or missing {exc})", path=path) from None
        if any(len(row) != len(names) for row in q):
            raise InputError(f"every q must have {len(names)} values", path=path, field="keyposes.q")
        if not np.all(np.isfinite(q)) or np.any(np.diff(times) < 0):
            raise InputError("q must be finite and times increasing", path=path, field="keyposes")
        return cls(robot=robot, joint_names=names, times=np.array(times), q=np.array(q), parts=parts)


def default_solver() -> str:
    """The preferred QP solver among those installed (SOLVER_PREFERENCE order, measured)."""
    for name in SOLVER_PREFERENCE:
        if name in qpsolvers.available_solvers:
            return name
    raise RetargetError("no QP solver installed for qpsolvers (pip install osqp)")


@dataclass
class Solution:
    """One key pose solve: q over joint_names, the merit, iterations taken and whether it converged."""

    q: np.ndarray
    cost: float
    iterations: int
    converged: bool


class Decoder:
    """Gauss-Newton on the direction tasks of DESIGN.md, one bounded QP per step, trust-region step rule."""

    def __init__(self, robot: RobotModel, *, solver: str | None = None, rest_weight: float = 1e-3,
                 damping: float = 1e-8, torso_weight: float = 10.0, max_iter: int = 100, tol: float = 1e-10,
                 rtol: float = 1e-6, stall: float = 1e-4,
                 trust_radius: float = 0.6, collision: bool = True, margin: float = 0.01,
                 activation: float = 0.06) -> None:
        self.robot = robot
        self.solver = solver or default_solver()
        if self.solver not in qpsolvers.available_solvers:
            raise RetargetError(f"QP solver '{self.solver}' is not installed "
                                f"(installed: {', '.join(qpsolvers.available_solvers)})")
        self.rest_weight = rest_weight
        self.damping = damping
        self.torso_weight = torso_weight
        self.max_iter = max_iter
        self.tol = tol
        self.rtol = rtol
        self.stall = stall
        self.trust_radius = trust_radius
        self.lower = robot.limits.lower
        self.upper = robot.limits.upper
        n = robot.dof
        self.W = np.ones(n)
        self.yaw_index, self.yaw_sign = self._yaw()
        self.collision = (SelfCollision(robot, margin=margin, activation=activation)
                          if collision and robot.collision_model is not None else None)

    def _yaw(self) -> tuple[int | None, float]:
        """Index of the torso yaw joint in joint_names and the sign that makes + a turn to the left."""
        r = self.robot
        if r.torso_yaw is None:
            return None, 1.0
        i = r.joint_names.index(r.torso_yaw)
        full = r.q_rest_full
        pin.computeJointJacobians(r.model, r.data, full)
        jid = r.model.getJointId(r.torso_yaw)
        axis = pin.getJointJacobian(r.model, r.data, jid, LWA)[3:, r.idx_v[i]]
        pin.updateFramePlacements(r.model, r.data)
        up = r.body_rotation()[:, 2]
        return i, (1.0 if axis @ up >= 0 else -1.0)

    def _evaluate(self, q: np.ndarray, targets: dict[str, np.ndarray], yaw: float | None,
                  jacobian: bool = True) -> tuple[np.ndarray, np.ndarray | None]:
        """Stacked weighted residual and its Jacobian over joint_names at q."""
        r = self.robot
        m, d = r.model, r.data
        full = r.full_q(q)
        if jacobian:
            pin.computeJointJacobians(m, d, full)
            pin.updateFramePlacements(m, d)
        else:
            pin.framesForwardKinematics(m, d, full)
        rb = d.oMf[r.body_frame].rotation @ r.body_axes
        res, jac = [], []
        if jacobian and targets:
            jw_body = pin.getFrameJacobian(m, d, r.body_frame, LWA)[3:, r.idx_v]
        for part, target in targets.items():
            fa, fb = r.part_frames[part]
            seg = d.oMf[fb].translation - d.oMf[fa].translation
            length = np.linalg.norm(seg)
            u = seg / length
            dw = rb @ target
            res.append(u - dw)
            if jacobian:
                ja = pin.getFrameJacobian(m, d, fa, LWA)[:3, r.idx_v]
                jb = pin.getFrameJacobian(m, d, fb, LWA)[:3, r.idx_v]
                ju = (np.eye(3) - np.outer(u, u)) / length @ (jb - ja)
                jac.append(ju + _skew(dw) @ jw_body)
        if yaw is not None and self.yaw_index is not None:
            i = self.yaw_index
            row = np.zeros(r.dof)
            row[i] = self.yaw_sign
            w = np.sqrt(self.torso_weight)
            res.append(np.array([w * (self.yaw_sign * (q[i] - r.rest[i]) - yaw)]))
            jac.append(w * row[None, :])
        if not res:
            return np.zeros(0), np.zeros((0, r.dof)) if jacobian else None
        return np.concatenate(res), (np.vstack(jac) if jacobian else None)

    def _cost(self, q: np.ndarray, residual: np.ndarray) -> float:
        """The merit: task residuals plus the rest-posture term."""
        e = q - self.robot.rest
        return float(residual @ residual + self.rest_weight * (self.W * e) @ e)

    def solve(self, targets: dict[str, np.ndarray], q0: np.ndarray, yaw: float | None = None) -> Solution:
        """Joint configuration pointing each part's segment along its body-frame target, from q0."""
        q = np.clip(np.asarray(q0, dtype=float), self.lower, self.upper)
        n = len(q)
        res, jac = self._evaluate(q, targets, yaw)
        f = self._cost(q, res)
        radius = self.trust_radius
        mu, lam = self.rest_weight, self.damping
        converged = False
        it = 0
        stalled = 0
        for it in range(1, self.max_iter + 1):
            H = jac.T @ jac + np.diag(mu * self.W + lam)
            g = jac.T @ res + mu * self.W * (q - self.robot.rest)
            lb = np.maximum(self.lower - q, -radius)
            ub = np.minimum(self.upper - q, radius)
            G = h = None
            if self.collision is not None:
                G, h = self.collision.rows(q)
            dq = self._qp(H, g, G, h, lb, ub)
            if dq is None:
                radius *= 0.25
                if radius < 1e-9:
                    break
                continue
            # predicted decrease of the Gauss-Newton model (without the Levenberg term)
            lin = res + jac @ dq
            e_new = q + dq - self.robot.rest
            pred = f - float(lin @ lin + mu * (self.W * e_new) @ e_new)
            step = float(np.max(np.abs(dq))) if n else 0.0
            if pred <= self.tol + self.rtol * f or step < 1e-10:
                converged = True
                break
            q_new = np.clip(q + dq, self.lower, self.upper)
            res_new, jac_new = self._evaluate(q_new, targets, yaw)
            f_new = self._cost(q_new, res_new)
            rho = (f - f_new) / pred
            log.debug("it %d f %.3e pred %.3e f_new %.3e rho %.3f step %.3e radius %.3e", it, f, pred, f_new, rho, step, radius)
            if rho > 1e-4:
                stalled = stalled + 1 if f - f_new < self.stall * f else 0
                q, res, jac, f = q_new, res_new, jac_new, f_new
                if stalled >= 3:  # large-residual tail: Gauss-Newton creeps; the pose no longer changes its cells
                    converged = True
                    break
                if rho > 0.75 and step > 0.9 * radius:
                    radius = min(2.0 * radius, np.pi)
            if rho < 0.25:
                radius = 0.25 * step
                if radius < 1e-9:
                    converged = True
                    break
        return Solution(q=q, cost=f, iterations=it, converged=converged)

    def _qp(self, H, g, G, h, lb, ub) -> np.ndarray | None:
        """One step's bounded QP."""
        try:
            return qpsolvers.solve_qp(H, g, G, h, lb=lb, ub=ub, solver=self.solver)
        except Exception as exc:  # solver backends raise their own error types
            log.debug("QP solver %s failed: %s", self.solver, exc)
            return None


def _skew(v: np.ndarray) -> np.ndarray:
    """Cross-product matrix: _skew(a) @ b == a x b."""
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


class SelfCollision:
    """Linearised distance constraints keeping each arm out of the body (torso, head, legs) and the other arm.

    Only arm-vs-body and arm-vs-arm pairs are checked, meshes become convex hulls (fast GJK), pairs touching at
    the rest pose or between adjacent links are left out (they cannot be separated), and a pair gives a row only
    when closer than `activation`.
    """

    def __init__(self, robot: RobotModel, margin: float = 0.01, activation: float = 0.06) -> None:
        self.robot = robot
        self.margin = margin
        self.activation = activation
        gm = robot.collision_model.copy()
        for obj in gm.geometryObjects:
            geom = obj.geometry
            if hasattr(geom, "buildConvexHull") and not isinstance(geom, pin.hppfcl.Convex):
                geom.buildConvexHull(True, "Qt")
                obj.geometry = geom.convex
        self.geom_model = gm
        groups = self._groups()
        pairs = []
        for a in groups["left"]:
            pairs += [(a, b) for b in groups["body"] + groups["right"]]
        for a in groups["right"]:
            pairs += [(a, b) for b in groups["body"]]
        gm.removeAllCollisionPairs()
        parents = robot.model.parents
        for a, b in pairs:
            ja, jb = gm.geometryObjects[a].parentJoint, gm.geometryObjects[b].parentJoint
            if ja == jb or parents[ja] == jb or parents[jb] == ja:
                continue
            gm.addCollisionPair(pin.CollisionPair(a, b))
        self.geom_data = pin.GeometryData(gm)
        d = self.distances(robot.q_rest_full)
        keep = [p for p, dist in zip(gm.collisionPairs, d) if dist > margin]
        gm.removeAllCollisionPairs()
        for p in keep:
            gm.addCollisionPair(p)
        self.geom_data = pin.GeometryData(gm)
        self.pairs = [(p.first, p.second) for p in gm.collisionPairs]

    def _groups(self) -> dict[str, list[int]]:
        """Geometry indices of each arm (everything beyond its first joint that moves it relative to the chest) and of the body."""
        r = self.robot
        m = r.model
        body = set(m.supports[m.frames[r.body_frame].parentJoint])
        roots = {}
        for side in ("left", "right"):
            joints = [j for part, (fa, fb) in r.part_frames.items() if part.startswith(side)
                      for j in m.supports[m.frames[fb].parentJoint] if j not in body]
            if joints:
                roots[side] = min(joints)
        groups = {"left": [], "right": [], "body": []}
        for i, obj in enumerate(self.geom_model.geometryObjects):
            support = set(m.supports[obj.parentJoint])
            side = next((s for s, root in roots.items() if root in support), "body")
            groups[side].append(i)
        return groups

    def distances(self, q_full: np.ndarray) -> np.ndarray:
        """Signed distance of every checked pair at q (metres; negative = penetration)."""
        r = self.robot
        if not self.geom_model.collisionPairs:
            return np.zeros(0)
        pin.computeDistances(r.model, r.data, self.geom_model, self.geom_data, q_full)
        return np.array([res.min_distance for res in self.geom_data.distanceResults])

    def rows(self, q: np.ndarray) -> tuple[np.ndarray | None, np.ndarray | None]:
        """G, h with G dq <= h meaning d_i + grad d_i . dq >= margin for every pair closer than activation."""
        r = self.robot
        full = r.full_q(q)
        dist = self.distances(full)
        close = np.flatnonzero(dist < self.activation)
        if close.size == 0:
            return None, None
        pin.computeJointJacobians(r.model, r.data, full)
        G, h = [], []
        for k in close:
            res = self.geom_data.distanceResults[int(k)]
            p1, p2 = res.getNearestPoint1(), res.getNearestPoint2()
            gap = p2 - p1
            n = gap / np.linalg.norm(gap) if np.linalg.norm(gap) > 1e-9 else -np.asarray(res.normal)
            if dist[k] < 0:
                n = np.asarray(res.normal) * (1.0 if (p2 - p1) @ res.normal <= 0 else -1.0) if np.linalg.norm(gap) <= 1e-9 else -n
            a, b = self.pairs[int(k)]
            j1 = self._point_jacobian(self.geom_model.geometryObjects[a].parentJoint, p1)
            j2 = self._point_jacobian(self.geom_model.geometryObjects[b].parentJoint, p2)
            G.append(-(n @ (j2 - j1)))
            h.append(dist[k] - self.margin)
        return np.array(G), np.array(h)

    def _point_jacobian(self, joint: int, point: np.ndarray) -> np.ndarray:
        """Linear Jacobian over joint_names of a point fixed to a joint's body (world coordinates)."""
        r = self.robot
        if joint == 0:
            return np.zeros((3, r.dof))
        j = pin.getJointJacobian(r.model, r.data, joint, LWA)[:, r.idx_v]
        return j[:3] - _skew(point - r.data.oMi[joint].translation) @ j[3:]


def _targets(score: Score, robot: RobotModel, t: float) -> tuple[dict[str, np.ndarray], dict[str, Symbol], float | None]:
    """Body-frame target per robot part at time t (score's own states, then ties to neighbours) and the torso yaw."""
    own: dict[str, Symbol] = {}
    for part in robot.parts:
        entry = score.state_at(part, t)
        if entry is not None and entry.symbol is not None:
            own[part] = entry.symbol
    targets = {p: s.vector() for p, s in own.items()}
    for part in robot.parts:
        tied = part
        while tied not in own and tied in NEIGHBOUR:
            tied = NEIGHBOUR[tied]
        if part not in targets and tied in own:
            targets[part] = own[tied].vector()
    torso = score.state_at("torso", t)
    # the torso holds its rest yaw until the score turns it (so nothing else, e.g. collision avoidance, twists it)
    yaw = np.radians(torso.rotation_deg) if torso is not None and torso.rotation_deg is not None else 0.0
    return targets, own, yaw


def pose_report(robot: RobotModel, q: np.ndarray, own: dict[str, Symbol]) -> dict[str, dict]:
    """Per part: target cell, the cell re-encoding the robot's segment gives, and the angle to the target's centre."""
    dirs = robot.segment_directions(q)
    out = {}
    for part, sym in own.items():
        achieved = Symbol.from_vector(dirs[part])
        out[part] = {"target": [sym.direction.value, sym.level.value],
                     "achieved": [achieved.direction.value, achieved.level.value],
                     "error_deg": round(angle_deg(dirs[part], sym.vector()), 4)}
    return out


def decode(score: Score, robot: RobotModel, *, q0: np.ndarray | None = None, **options) -> KeyPoses:
    """Key poses of a score on a robot: at every time any part reaches a state, one warm-started solve."""
    decoder = options.pop("decoder", None) or Decoder(robot, **options)
    skipped = sorted(p for p in score.parts if p in SEGMENTS and p not in robot.parts and score.parts[p])
    if skipped:
        log.warning("%s has no %s: those columns are skipped", robot.name, ", ".join(skipped))
    if score.parts.get("torso") and any(e.rotation_deg for e in score.parts["torso"]) and decoder.yaw_index is None:
        log.warning("%s has no torso yaw joint: torso rotation is skipped", robot.name)
    q = robot.rest.copy() if q0 is None else np.asarray(q0, dtype=float)
    times, poses, reports = [], [], []
    for t in score.times():
        targets, own, yaw = _targets(score, robot, t)
        q = decoder.solve(targets, q, yaw).q
        times.append(t)
        poses.append(q.copy())
        reports.append(pose_report(robot, q, own))
    return KeyPoses(robot=robot.name, joint_names=list(robot.joint_names), times=np.array(times),
                    q=np.array(poses).reshape(len(times), robot.dof), parts=reports)


def error_table(keyposes: KeyPoses) -> str:
    """Per part: median and worst angle error and how many key poses re-encode to the target cell."""
    stats: dict[str, list[tuple[float, bool]]] = {}
    for pose in keyposes.parts:
        for part, info in pose.items():
            stats.setdefault(part, []).append((float(info["error_deg"]), info["achieved"] == info["target"]))
    rows = [f"{'part':<16} {'median deg':>10} {'max deg':>8} {'same cell':>10}"]
    for part, vals in stats.items():
        err = np.array([v[0] for v in vals])
        same = sum(v[1] for v in vals)
        rows.append(f"{part:<16} {np.median(err):>10.2f} {err.max():>8.2f} {same:>5}/{len(vals):<4}")
    return "\n".join(rows)
