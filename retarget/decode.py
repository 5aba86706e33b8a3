"""The decoder: a QP on the robot's Pinocchio model turns a Score's states into key poses."""

from __future__ import annotations

import json
import logging
from collections.abc import Iterator
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import coal
import daqp
import numpy as np
import pinocchio as pin
import qpsolvers

from .errors import InputError, RetargetError
from .io.atomic import atomic_write_text
from .io.text import read_json
from .kinematics import segment_vectors
from .notation import SEGMENTS, Direction, Level, Score, Symbol, angle_deg, cell_indices
from .robot import RobotModel

log = logging.getLogger(__name__)

# Preferred QP solvers, fastest first as measured on the decoder's QPs (g1, 15 variables, bounds; see the
# report of problems/decode_bench.py's author): daqp, quadprog, proxqp, clarabel, osqp. The first installed wins.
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
        data = read_json(path)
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
    """Gauss-Newton on the direction tasks of DESIGN.md: one bounded QP per step (trust radius, joint limits,
    collision and cell rows), backtracking until the actual decrease matches the model's.

    The radius grows by `growth` after a well-predicted step that reached it (1.5 took fewer steps than 2 on the
    gesture library and the cell pairs); a well-predicted full step gaining under `settle` times the tolerance ends
    the iteration without the QP that would only confirm it (5 kept every accuracy figure of the benchmark)."""

    def __init__(self, robot: RobotModel, *, solver: str | None = None, rest_weight: float = 1e-3,
                 damping: float = 1e-4, torso_weight: float = 10.0, max_iter: int = 100, tol: float = 2e-5,
                 rtol: float = 1e-6, stall: float = 1e-4, settle: float = 5.0,
                 trust_radius: float = 0.6, growth: float = 1.5, collision: bool = True, margin: float = 0.01,
                 activation: float = 0.04, seed_samples: int = 100_000, seed_checks: int = 64,
                 seeds_tried: int = 4) -> None:
        self.robot = robot
        self.seed_samples = seed_samples
        self.seed_checks = seed_checks
        self.seeds_tried = seeds_tried
        self._seed_table: dict[str, dict] = {}
        self._samples: dict[str, tuple[np.ndarray, np.ndarray]] = {}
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
        self.settle = settle
        self.growth = growth
        self.trust_radius = trust_radius
        self.lower = robot.limits.lower
        self.upper = robot.limits.upper
        n = robot.dof
        self.W = np.ones(n)
        self._rest_w = self.rest_weight * self.W   # per-joint weights of the rest term
        self._hessian_diag = np.diag(self._rest_w + self.damping)
        self.yaw_index, self.yaw_sign = self._yaw()
        self._yaw_weight = float(np.sqrt(torso_weight))
        self.collision = (SelfCollision(robot, margin=margin, activation=activation)
                          if collision and robot.collision_model is not None else None)
        # does any decoded joint move the chest frame (then targets turn with it and enter the Jacobian)?
        body_support = set(robot.model.supports[robot.model.frames[robot.body_frame].parentJoint])
        self.body_moves = any(robot.model.getJointId(j) in body_support for j in robot.joint_names)
        self.arms = {side: [f"{side}_{p}" for p in ("upper_arm", "forearm")] for side in ("left", "right")
                     if all(f"{side}_{p}" in robot.parts for p in ("upper_arm", "forearm"))}
        self.arm_index = {side: self._arm_joints(parts) for side, parts in self.arms.items()}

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

    def _arm_joints(self, parts: list[str]) -> np.ndarray:
        """Indices in joint_names of the joints moving these parts relative to the chest (hand joints included)."""
        r = self.robot
        m = r.model
        body = set(m.supports[m.frames[r.body_frame].parentJoint])
        side = parts[0].split("_")[0]
        ids = {j for p, (fa, fb) in r.part_frames.items() if p.startswith(side)
               for j in m.supports[m.frames[fb].parentJoint] if j not in body}
        return np.array([i for i, n in enumerate(r.joint_names) if m.getJointId(n) in ids], dtype=int)

    def _task(self, targets: dict[str, np.ndarray]) -> tuple:
        """One solve's targets: part names, frames used, the [part, frame] matrix taking frame positions to segment
        vectors (+1 at the segment's end, -1 at its start: one product instead of gathers), target matrix."""
        parts = list(targets)
        frames = sorted({f for p in parts for f in self.robot.part_frames[p]})
        where = {f: i for i, f in enumerate(frames)}
        ends = np.zeros((len(parts), len(frames)))
        for i, p in enumerate(parts):
            fa, fb = self.robot.part_frames[p]
            ends[i, where[fa]], ends[i, where[fb]] = -1.0, 1.0
        T = np.array([targets[p] for p in parts]).reshape(len(parts), 3)
        return parts, frames, ends, T

    def _evaluate(self, q: np.ndarray, targets: dict[str, np.ndarray] | tuple, yaw: float | None,
                  jacobian: bool = True) -> tuple[np.ndarray, np.ndarray | None]:
        """Stacked residual and its Jacobian over joint_names at q (torso row weighted)."""
        task = targets if isinstance(targets, tuple) else self._task(targets)
        res, at = self._residual(q, task, yaw)
        return res, self._jacobian(task, at) if jacobian else None

    def _residual(self, q: np.ndarray, task: tuple, yaw: float | None) -> tuple[np.ndarray, tuple]:
        """Stacked residual at q, and what its Jacobian reuses (the joint Jacobians are computed too: a line
        search trial that is accepted needs them, and they cost no more than the kinematics alone)."""
        r = self.robot
        m, d = r.model, r.data
        parts, frames, ends, T = task
        pin.computeJointJacobians(m, d, r.full_q(q))
        pin.updateFramePlacements(m, d)
        oMf = d.oMf
        k = 3 * len(parts)
        res = np.empty(k + (1 if yaw is not None and self.yaw_index is not None else 0))
        u = length = dw = rb = None
        if parts:
            rb = oMf[r.body_frame].rotation @ r.body_axes
            pos = np.array([oMf[f].translation for f in frames])
            seg = ends @ pos
            length = np.sqrt(np.einsum("ij,ij->i", seg, seg))
            u = seg / length[:, None]
            dw = T @ rb.T
            res[:k] = (u - dw).ravel()
        if len(res) > k:
            i = self.yaw_index
            res[k] = self._yaw_weight * (self.yaw_sign * (q[i] - r.rest[i]) - yaw)
        return res, (len(res), u, length, dw, rb)

    def _jacobian(self, task: tuple, at: tuple) -> np.ndarray:
        """The residual's Jacobian over joint_names, from the joint Jacobians _residual left in the data."""
        r = self.robot
        m, d = r.model, r.data
        parts, frames, ends, T = task
        rows, u, length, dw, _ = at
        k = 3 * len(parts)
        jac = np.zeros((rows, r.dof))
        if parts:
            # linear Jacobian of each frame origin (Pinocchio masks the joints that do not support it)
            lin = np.array([pin.getFrameJacobian(m, d, f, LWA)[:3] for f in frames])[:, :, r.idx_v]
            # d u = (I - u u^T) / |seg| d seg
            proj = (_EYE3 - u[:, :, None] * u[:, None, :]) / length[:, None, None]
            ju = proj @ (ends @ lin.reshape(len(frames), -1)).reshape(len(parts), 3, -1)
            if self.body_moves:  # the target turns with the chest: d(u - R t) = d u + (R t) x w
                skew = (dw @ _LEVI_CIVITA).reshape(-1, 3, 3)
                ju += skew @ pin.getFrameJacobian(m, d, r.body_frame, LWA)[3:, r.idx_v]
            jac[:k] = ju.reshape(-1, r.dof)
        if rows > k:
            jac[k, self.yaw_index] = self._yaw_weight * self.yaw_sign
        return jac

    def _cost(self, q: np.ndarray, residual: np.ndarray) -> float:
        """The merit: task residuals plus the rest-posture term."""
        e = q - self.robot.rest
        return float(residual @ residual + (self._rest_w * e) @ e)

    def solve(self, targets: dict[str, np.ndarray], q0: np.ndarray, yaw: float | None = None,
              cells: dict[str, Symbol] | None = None) -> Solution:
        """Joint configuration pointing each part's segment along its body-frame target, from q0.

        With `cells` (the score's own symbols), an arm whose segments do not re-encode to their target cells is
        solved again from sampled configurations of that arm lying in those cells (plain, then with rows keeping
        each segment inside its cell); the warm start's solution stays wherever no such start does better.
        """
        q0 = np.clip(np.asarray(q0, dtype=float), self.lower, self.upper)
        sol = self._solve_from(targets, q0, yaw)
        if not cells:
            return sol
        for side in self._missed_sides(sol.q, cells):
            sol = self._reseed(side, sol, q0, targets, yaw, cells)
        return sol

    def _solve_from(self, targets: dict[str, np.ndarray], start: np.ndarray, yaw: float | None,
                    keep: dict[str, Symbol] | None = None) -> Solution:
        """Solve without collision rows; where that pose collides, solve again from the start with the rows."""
        sol = self._gauss_newton(targets, start, yaw, collide=False, keep=keep)
        col = self.collision
        if col is not None and col.collides(self.robot.full_q(sol.q)):
            sol = self._gauss_newton(targets, start, yaw, collide=True, keep=keep)
        return sol

    def _missed_sides(self, q: np.ndarray, cells: dict[str, Symbol]) -> list[str]:
        """Arms with a part whose achieved cell differs from its target cell."""
        named = [(side, p) for side, parts in self.arms.items() for p in parts if p in cells]
        if not named:
            return []
        r = self.robot
        pin.framesForwardKinematics(r.model, r.data, r.full_q(q))
        oMf = r.data.oMf
        seg = np.array([oMf[r.part_frames[p][1]].translation - oMf[r.part_frames[p][0]].translation for _, p in named])
        got = _cell_keys(seg @ (oMf[r.body_frame].rotation @ r.body_axes))  # rows: body-frame segment vectors
        missed = {side for (side, p), g in zip(named, got) if int(g) != _symbol_key(cells[p])}
        return [side for side in self.arms if side in missed]

    def _reseed(self, side: str, sol: Solution, q0: np.ndarray, targets: dict[str, np.ndarray], yaw: float | None,
                cells: dict[str, Symbol]) -> Solution:
        """Re-solve one arm from sampled starts (see _starts). The first start that lands this arm in its cells,
        and no other arm out of cells it was in, wins; otherwise the lowest cost (the warm start's solution unless
        one is better)."""
        parts = self.arms[side]
        if not all(p in cells for p in parts):
            return sol
        missed = set(self._missed_sides(sol.q, cells))
        best = sol
        for start, keep in self._starts(side, (sol.q, q0), cells):
            trial = self._solve_from(targets, start, yaw, keep=keep)
            if set(self._missed_sides(trial.q, cells)) <= missed - {side}:
                return trial
            if trial.cost < best.cost - 1e-6:
                best = trial
        return best

    def _starts(self, side: str, bases: tuple[np.ndarray, ...], cells: dict[str, Symbol]
                ) -> Iterator[tuple[np.ndarray, dict | None]]:
        """Collision-free starts for one arm, as (configuration, cells to keep), each made only when the ones before
        it failed: up to `seeds_tried` collision-free samples among `seed_checks` spread over those in the target
        cells, nearest the cells' centres first (plain, then keeping the cells), then the two samples nearest the
        targets where nearer than the solution (it stopped in a local minimum). A sample takes the other joints from the first of `bases` (the solution, then the warm
        start: collision rows may have moved the other arm or the head into the way) where it does not collide.
        Colliding samples are passed over: on g1, pushing one out of collision under the cell rows cost 19 ms a
        time and found no reachable cell pair that a free sample did not."""
        parts = self.arms[side]
        idx = self.arm_index[side]
        col = self.collision

        distinct = [b for k, b in enumerate(bases) if not any(np.array_equal(b, a) for a in bases[:k])]

        def placed(seed: np.ndarray) -> tuple[np.ndarray, bool]:
            for base in distinct:
                start = base.copy()
                start[idx] = seed
                if col is None or not col.collides(self.robot.full_q(start)):
                    return start, False
            return start, True

        kept = {p: cells[p] for p in parts}
        tried = 0
        qs, vecs = self._samples_of(side)
        members = self._seeds(side).get(tuple(_symbol_key(cells[p]) for p in parts), ())
        if len(members) > self.seed_checks:   # spread over the pair (its centre may be all collision), centre first
            members = members[np.linspace(0, len(members) - 1, self.seed_checks).astype(int)]
        for i in members:
            start, hit = placed(qs[i])
            if not hit:
                yield start, None
                yield start, kept
                tried += 1
                if tried >= self.seeds_tried:
                    break
        goal = np.array([cells[p].vector() for p in parts])
        dirs = self.robot.segment_directions(bases[0])
        current = sum(2.0 - 2.0 * float(dirs[p] @ g) for p, g in zip(parts, goal))
        cost = 2.0 * len(parts) - 2.0 * np.einsum("nkj,kj->n", vecs, goal)
        two = np.argpartition(cost, 1)[:2] if len(cost) > 2 else np.arange(len(cost))
        for i in two[np.argsort(cost[two])]:
            if cost[i] < current - 1e-3:
                start, hit = placed(qs[i])
                if not hit:
                    yield start, None

    def prepare(self) -> "Decoder":
        """Build the per-arm tables of sampled starts now (else on the first key pose that needs one)."""
        for side in self.arms:
            self._seeds(side)
        return self

    def _seeds(self, side: str) -> dict[tuple[int, ...], np.ndarray]:
        """Indices of one arm's samples (see _samples_of) per cell pair of its upper arm and forearm, nearest their
        cells' centres first (built on first use)."""
        if side not in self._seed_table:
            qs, vecs = self._samples_of(side)
            keys = _cell_keys(vecs.reshape(-1, 3)).reshape(len(qs), -1)
            centres = np.array([_CELL_CENTRES[c] for c in range(-2, 24)])[keys + 2]
            order = np.lexsort((-np.einsum("nkj,nkj->n", vecs, centres), *keys.T[::-1]))
            sorted_keys = keys[order]
            bounds = np.flatnonzero(np.r_[True, np.any(sorted_keys[1:] != sorted_keys[:-1], axis=1), True])
            self._seed_table[side] = {tuple(int(c) for c in sorted_keys[a]): order[a:b]
                                      for a, b in zip(bounds[:-1], bounds[1:])}
        return self._seed_table[side]

    def _samples_of(self, side: str) -> tuple[np.ndarray, np.ndarray]:
        """`seed_samples` uniform samples of one arm's joints (the rest at rest) and the unit body-frame directions
        of its upper arm and forearm at each (a fixed seed: decoding is repeatable)."""
        if side not in self._samples:
            r = self.robot
            idx = self.arm_index[side]
            rng = np.random.default_rng(0)
            qs = np.tile(r.rest, (self.seed_samples, 1))
            qs[:, idx] = rng.uniform(self.lower[idx], self.upper[idx], size=(self.seed_samples, len(idx)))
            vecs = segment_vectors(r, qs, [r.part_frames[p] for p in self.arms[side]])
            vecs /= np.linalg.norm(vecs, axis=2, keepdims=True)
            self._samples[side] = (qs[:, idx], vecs)
        return self._samples[side]

    def _gauss_newton(self, targets: dict[str, np.ndarray], q: np.ndarray, yaw: float | None,
                      collide: bool, keep: dict[str, Symbol] | None = None) -> Solution:
        """Gauss-Newton from q: each step a bounded QP inside a trust radius, then backtracking until the actual
        decrease matches the model's (the radius follows the accepted step). With collide, linearised distance rows
        at every iterate (steps into collision are refused); with keep, rows holding each named part in its cell."""
        n = len(q)
        col = self.collision if collide else None
        task = self._task(targets)
        res, at = self._residual(q, task, yaw)
        jac = self._jacobian(task, at)
        G, h, dmin = self._rows(q, targets, res, jac, col, keep)
        f = self._cost(q, res)
        radius = self.trust_radius
        w = self._rest_w
        rest = self.robot.rest
        debug = log.isEnabledFor(logging.DEBUG)
        converged = False
        it = 0
        stalled = 0
        for it in range(1, self.max_iter + 1):
            H = jac.T @ jac + self._hessian_diag
            g = jac.T @ res + w * (q - rest)
            lb = np.maximum(self.lower - q, -radius)
            ub = np.minimum(self.upper - q, radius)
            dq = self._qp(H, g, G, h, lb, ub)
            if dq is None and G is not None:  # linearised constraints out of reach: ask only for no worsening
                dq = self._qp(H, g, G, np.maximum(h, 0.0), lb, ub)
            if dq is None:
                radius *= 0.25
                if radius < 1e-9:
                    break
                continue
            # predicted decrease of the Gauss-Newton model (without the Levenberg term)
            lin = res + jac @ dq
            e_new = q + dq - rest
            pred = f - float(lin @ lin + (w * e_new) @ e_new)
            step = float(np.abs(dq).max()) if n else 0.0
            if pred <= self.tol + self.rtol * f or step < 1e-10:
                converged = True
                break
            # backtrack along the step (cheap: kinematics only) until the actual decrease matches the model's
            alpha, accepted, model = 1.0, False, pred
            while alpha * step > 1e-9:
                q_new = np.minimum(np.maximum(q + alpha * dq, self.lower), self.upper)
                res_new, at = self._residual(q_new, task, yaw)
                f_new = self._cost(q_new, res_new)
                rho = (f - f_new) / max(model, 1e-300)
                closest = None
                if rho > 1e-4 and col is not None:
                    closest = col._closest(self.robot.full_q(q_new), col.activation)
                    floor = 0.0 if dmin >= 0.0 else dmin - 1e-9
                    if min((res.min_distance for res in closest[1]), default=float("inf")) < floor:
                        rho = -1.0  # the step went into (or deeper into) a collision
                if rho > 1e-4 and keep and not self._in_cells(task, at, keep):
                    rho = -1.0  # the step left a cell it was to keep
                if debug:
                    log.debug("iteration %d: cost %.3e, predicted %.3e, ratio %.3f, step %.3e, radius %.3e",
                              it, f, pred, rho, alpha * step, radius)
                if rho > 1e-4:
                    accepted = True
                    break
                alpha *= 0.3
                lin = res + alpha * (jac @ dq)
                e_new = q + alpha * dq - rest
                model = f - float(lin @ lin + (w * e_new) @ e_new)
            if not accepted:
                converged = True
                break
            stalled = stalled + 1 if f - f_new < self.stall * f else 0
            done = alpha == 1.0 and 0.5 < rho < 2.0 and f - f_new <= self.settle * (self.tol + self.rtol * f)
            q, res, f = q_new, res_new, f_new
            if done:
                converged = True
                break
            jac = self._jacobian(task, at)
            if col is not None or keep:
                G, h, dmin = self._rows(q, targets, res, jac, col, keep, closest)
            if stalled >= 3:  # large-residual tail: Gauss-Newton creeps; the pose no longer changes its cells
                converged = True
                break
            if alpha == 1.0 and rho > 0.75 and step > 0.9 * radius:
                radius = min(self.growth * radius, np.pi)
            elif alpha < 1.0 or rho < 0.25:
                radius = max(alpha * step, 1e-3)
        return Solution(q=q, cost=f, iterations=it, converged=converged)

    def _in_cells(self, task: tuple, at: tuple, keep: dict[str, Symbol]) -> bool:
        """Whether every part in keep lies in its cell at the configuration _residual just evaluated."""
        parts, u, body = task[0], at[1], at[4]
        kept = [parts.index(p) for p in keep]
        return bool(np.all(_cell_keys(u[kept] @ body) == [_symbol_key(sym) for sym in keep.values()]))

    def _rows(self, q, targets, res, jac, col, keep, closest=None) -> tuple[np.ndarray | None, np.ndarray | None, float]:
        """Inequality rows G dq <= h (collision distances; for parts in keep, their cells' half-spaces) and the
        smallest signed distance at q."""
        rows, dmin = [], float("inf")
        if col is not None:
            G, h, dmin = col.rows(q, closest)
            rows.append((G, h))
        if keep:
            rb = self.robot.body_rotation()
            parts = list(targets)
            for part, sym in keep.items():
                k = parts.index(part)
                u = res[3 * k:3 * k + 3] + rb @ targets[part]
                ju = jac[3 * k:3 * k + 3]
                normals, offsets = _cell_halfspaces(sym)
                a = normals @ rb.T  # world-frame normals: a . u >= offset inside the cell
                rows.append((-(a @ ju), a @ u - offsets))
        rows = [r for r in rows if r[0] is not None]
        if not rows:
            return None, None, dmin
        return np.vstack([r[0] for r in rows]), np.concatenate([r[1] for r in rows]), dmin

    def _qp(self, H, g, G, h, lb, ub) -> np.ndarray | None:
        """One step's bounded QP (daqp called directly: qpsolvers' conversions cost more than these small QPs)."""
        if self.solver == "daqp":
            n = len(g)
            A, upper, lower = (np.zeros((0, n)), ub, lb) if G is None else (
                G, np.concatenate([ub, h]), np.concatenate([lb, np.full(len(h), -1e30)]))
            x, _, exitflag, _ = daqp.solve(H, g, A, upper, lower, np.zeros(len(upper), dtype=np.intc))
            return x if exitflag > 0 else None
        try:
            return qpsolvers.solve_qp(H, g, G, h, lb=lb, ub=ub, solver=self.solver)
        except Exception as exc:  # solver backends raise their own error types
            log.debug("QP solver %s failed: %s", self.solver, exc)
            return None


_CELL_CENTRES: dict[int, np.ndarray] = {}


def _cell_keys(vectors: np.ndarray) -> np.ndarray:
    """Integer id of each [N, 3] body-frame direction's cell (-1 place high, -2 place low, else 3 * sector + level)."""
    sector, level = cell_indices(np.asarray(vectors, dtype=float))
    return np.where(sector < 0, -1 - level // 2, 3 * sector + level)


def _cell_key(v: np.ndarray) -> int:
    """The cell id of one direction."""
    return int(_cell_keys(np.asarray(v, dtype=float)[None, :])[0])


@lru_cache(maxsize=None)
def _symbol_key(sym: Symbol) -> int:
    """The cell id of a symbol (cached: symbols are few)."""
    return _cell_key(sym.vector())


def _fill_centres() -> None:
    """Unit centre direction of every cell id."""
    for d in Direction:
        for lv in Level:
            v = Symbol(d, lv).vector()
            _CELL_CENTRES.setdefault(_cell_key(v), v)


def _cell_halfspaces(sym: Symbol, inset_deg: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Body-frame half-spaces n . v >= c whose intersection (on the unit sphere) is the symbol's cell, inset a little."""
    e = np.radians(inset_deg)
    z = np.array([0.0, 0.0, 1.0])
    if sym.direction is Direction.PLACE:
        limit = np.cos(np.radians(22.5) - e)
        return (z[None, :], np.array([limit])) if sym.level is Level.HIGH else (-z[None, :], np.array([limit]))
    theta = {Level.HIGH: (22.5, 67.5), Level.MIDDLE: (67.5, 112.5), Level.LOW: (112.5, 157.5)}[sym.level]
    lo, hi = np.radians(theta[0]) + e, np.radians(theta[1]) - e
    phi = np.radians(Symbol(sym.direction, Level.MIDDLE).angles_deg()[1])
    a, b = phi - np.radians(22.5) + e, phi + np.radians(22.5) - e
    normals = np.array([-z, z, [-np.sin(a), np.cos(a), 0.0], [np.sin(b), -np.cos(b), 0.0]])
    offsets = np.array([-np.cos(lo), np.cos(hi), 0.0, 0.0])
    return normals, offsets


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise cross products of [m, 3] arrays (np.cross costs several times more on these small arrays)."""
    return np.stack([a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1], a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2],
                     a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]], axis=1)


_EYE3 = np.eye(3)
# [3, 9]: (a @ _LEVI_CIVITA).reshape(3, 3) is the cross-product matrix of a (eps[i, j, k] a_j, laid out [j, 3 i + k])
_LEVI_CIVITA = np.zeros((3, 3, 3))
for _i, _j, _k in ((0, 1, 2), (1, 2, 0), (2, 0, 1)):
    _LEVI_CIVITA[_j, _i, _k], _LEVI_CIVITA[_k, _i, _j] = 1.0, -1.0
_LEVI_CIVITA = _LEVI_CIVITA.reshape(3, 9)


class SelfCollision:
    """Linearised distance constraints keeping each arm out of the torso, the head and the other arm.

    Only arm-vs-body and arm-vs-arm pairs are checked (legs are not part of the body here), meshes become convex
    hulls (fast GJK), pairs closer than the margin at the rest pose or between adjacent links are left out (they
    cannot be separated), coal's collision test with a security margin (cheaper than a distance) picks the pairs
    worth an exact distance, and only pairs closer than `activation` give rows.
    """

    def __init__(self, robot: RobotModel, margin: float = 0.01, activation: float = 0.06) -> None:
        self.robot = robot
        self.margin = margin
        self.activation = activation
        gm = robot.collision_model.copy()
        for obj in gm.geometryObjects:
            geom = obj.geometry
            if hasattr(geom, "buildConvexHull") and not isinstance(geom, coal.Convex):
                geom.buildConvexHull(True, "Qt")
                obj.geometry = geom.convex
            obj.geometry.computeLocalAABB()
        self.geom_model = gm
        groups = self._groups()
        candidates = [(a, b) for a in groups["left"] for b in groups["body"] + groups["right"]]
        candidates += [(a, b) for a in groups["right"] for b in groups["body"]]
        parents = robot.model.parents
        objs = gm.geometryObjects
        at_rest = pin.GeometryData(gm)
        self.pairs: list[tuple[int, int]] = []
        pin.framesForwardKinematics(robot.model, robot.data, robot.q_rest_full)
        pin.updateGeometryPlacements(robot.model, robot.data, gm, at_rest)
        for a, b in candidates:
            ja, jb = objs[a].parentJoint, objs[b].parentJoint
            if ja == jb or parents[ja] == jb or parents[jb] == ja:
                continue
            if coal_distance(objs[a].geometry, at_rest.oMg[a], objs[b].geometry, at_rest.oMg[b])[0] > margin:
                self.pairs.append((a, b))
        gm.removeAllCollisionPairs()
        for a, b in self.pairs:
            gm.addCollisionPair(pin.CollisionPair(a, b))
        self.joint_of = [int(o.parentJoint) for o in objs]
        self._flagging: dict[float, pin.GeometryData] = {}   # per security margin (see _placed)
        self._broad: pin.BroadPhaseManager_NaiveCollisionManager | None = None   # on the _TOUCH data

    def _groups(self) -> dict[str, list[int]]:
        """Geometry indices of each arm, and of the body: the links carrying the chest (torso, pelvis) and the head."""
        r = self.robot
        m = r.model
        body = set(m.supports[m.frames[r.body_frame].parentJoint])
        roots, head = {}, set()
        for side in ("left", "right"):
            joints = [j for part, (fa, fb) in r.part_frames.items() if part.startswith(side)
                      for j in m.supports[m.frames[fb].parentJoint] if j not in body]
            if joints:
                roots[side] = min(joints)
        if "head" in r.part_frames:
            head = {j for j in m.supports[m.frames[r.part_frames["head"][1]].parentJoint] if j not in body}
        groups = {"left": [], "right": [], "body": []}
        for i, obj in enumerate(self.geom_model.geometryObjects):
            support = set(m.supports[obj.parentJoint])
            side = next((s for s, root in roots.items() if root in support), None)
            if side is not None:
                groups[side].append(i)
            elif obj.parentJoint in body or support & head:
                groups["body"].append(i)
        return groups

    def _placed(self, q_full: np.ndarray, within: float) -> pin.GeometryData:
        """Geometry data at q whose collision requests flag every pair closer than `within` (one per margin)."""
        r = self.robot
        gd = self._flagging.get(within)
        if gd is None:
            gd = self._flagging[within] = pin.GeometryData(self.geom_model)
            for req in gd.collisionRequests:
                req.security_margin = within
        pin.framesForwardKinematics(r.model, r.data, q_full)
        pin.updateGeometryPlacements(r.model, r.data, self.geom_model, gd)
        return gd

    def _closest(self, q_full: np.ndarray, within: float) -> tuple[np.ndarray, list]:
        """Indices of pairs closer than `within` (coal's margin test), and their exact distance results."""
        if not self.pairs:
            return np.zeros(0, dtype=int), []
        gd = self._placed(q_full, within)
        pin.computeCollisions(self.geom_model, gd, False)
        near = [k for k, res in enumerate(gd.collisionResults) if res.isCollision()]
        return np.array(near, dtype=int), [pin.computeDistance(self.geom_model, gd, k) for k in near]

    def collides(self, q_full: np.ndarray) -> bool:
        """Whether some checked pair touches (closer than 1 um): coal's broad phase (bounding boxes first) with its
        exact narrow phase on the convex hulls, stopping at the first hit; on 3000 random g1 poses it agreed with the
        signed distances everywhere, at 35 us against 460 us for the distances (penetration depths are costly)."""
        if not self.pairs:
            return False
        gd = self._placed(q_full, _TOUCH)
        if self._broad is None:
            self._broad = pin.BroadPhaseManager_NaiveCollisionManager(self.robot.model, self.geom_model, gd)
        self._broad.update(False)
        return bool(pin.computeCollisions(self._broad, True))

    def min_distance(self, q_full: np.ndarray, within: float | None = None) -> float:
        """Smallest signed distance over the checked pairs closer than `within` (default: activation; metres,
        negative = penetration; inf when none is that close)."""
        _, results = self._closest(q_full, self.activation if within is None else within)
        return min((res.min_distance for res in results), default=float("inf"))

    def rows(self, q: np.ndarray, closest: tuple | None = None) -> tuple[np.ndarray | None, np.ndarray | None, float]:
        """G, h with G dq <= h meaning d_i + grad d_i . dq >= margin for every pair closer than activation, and
        the smallest signed distance (inf when no pair is that close). `closest`: this q's _closest(activation),
        computed after the joint Jacobians at q (then they are not computed again)."""
        r = self.robot
        full = r.full_q(q)
        near, results = closest if closest is not None else self._closest(full, self.activation)
        close = [(k, res) for k, res in zip(near, results) if res.min_distance < self.activation]
        if not close:
            return None, None, float("inf")
        if closest is None:
            pin.computeJointJacobians(r.model, r.data, full)
        dist = np.array([res.min_distance for _, res in close])
        p1 = np.array([res.getNearestPoint1() for _, res in close])
        p2 = np.array([res.getNearestPoint2() for _, res in close])
        normal = np.array([res.normal for _, res in close])
        # apart: the unit vector between the witness points (object 1 to object 2); touching: coal's normal
        gap = p2 - p1
        apart = dist > 1e-9
        normal[apart] = gap[apart] / np.linalg.norm(gap[apart], axis=1, keepdims=True)
        j1 = [self.joint_of[self.pairs[k][0]] for k, _ in close]
        j2 = [self.joint_of[self.pairs[k][1]] for k, _ in close]
        # n . (linear velocity of a point p on joint j) = [n, (p - o_j) x n] . (v_j, w_j)
        joints = sorted(set(j1) | set(j2))
        slot = {j: i for i, j in enumerate(joints)}
        jac = np.array([pin.getJointJacobian(r.model, r.data, j, LWA)[:, r.idx_v] if j else np.zeros((6, r.dof))
                        for j in joints])
        origin = np.array([r.data.oMi[j].translation for j in joints])
        s1 = [slot[j] for j in j1]
        s2 = [slot[j] for j in j2]
        c1 = np.hstack([normal, _cross(p1 - origin[s1], normal)])
        c2 = np.hstack([normal, _cross(p2 - origin[s2], normal)])
        G = np.einsum("mi,mij->mj", c1, jac[s1]) - np.einsum("mi,mij->mj", c2, jac[s2])
        return G, dist - self.margin, float(dist.min())


_DIST_REQUEST = coal.DistanceRequest()
_TOUCH = 1e-6  # security margin of the collision verdict: pairs closer than this (1 um) count as colliding


def coal_distance(g1, m1: pin.SE3, g2, m2: pin.SE3) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
    """Signed distance, witness points and unit normal (from object 1 to object 2) of two placed geometries."""
    res = coal.DistanceResult()
    coal.distance(g1, coal.Transform3s(m1.rotation, m1.translation),
                        g2, coal.Transform3s(m2.rotation, m2.translation), _DIST_REQUEST, res)
    p1, p2 = np.array(res.getNearestPoint1()), np.array(res.getNearestPoint2())
    normal = np.array(res.normal)
    if res.min_distance > 1e-9:
        normal = (p2 - p1) / np.linalg.norm(p2 - p1)
    return float(res.min_distance), p1, p2, normal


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
        q = decoder.solve(targets, q, yaw, cells=own).q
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


_fill_centres()
