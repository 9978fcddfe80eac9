"""Reachability: can the arm put its tool on a fixture's task points, held the way the task needs?

A fixture whose task points lie outside the arm's workspace fails a run only minutes in, with a
``joint_position_limit`` stop. :class:`Reach` answers the question before any physics runs, by
inverse kinematics on a private ``MjData`` of the scene's model: MuJoCo's bounded nonlinear least
squares (:func:`mujoco.minimize.least_squares`, as in MuJoCo's IK tutorial) on the residual

    ``r(q) = [p_tcp(q) − p*,  ρ · (q_tcp(q) ⊖ q*),  λ · (q − q₀)]``

— the TCP position error (m), the orientation error as a rotation vector (rad, ``mju_subQuat``)
scaled by ``ρ`` = :data:`ORIENTATION_SCALE` m/rad, and a weak pull ``λ`` = :data:`POSTURE_WEIGHT`
toward the start posture ``q₀`` (the posture the controllers' null-space task keeps) — with its
Jacobian from :func:`mujoco.mj_jacSite` and box bounds: the model's ``jnt_range`` narrowed by the
safety layer's ``joint_margin`` (:class:`~tactile_skills.robot.safety.SafetyLimits`) plus
:data:`HEADROOM` for the controller's tracking error.

Each point is solved warm-started from the previous point's solution (neighbouring points of a
continuous motion) and, failing that, along an approach from the start pose: the TCP pose at
``q₀`` moved to the point in :data:`APPROACH_STEPS` steps, each solved from the last — the
posture a controller moving the tool there from the start reaches, not some far branch of the
inverse kinematics. A point is reachable when a solution puts the TCP within
:data:`POSITION_TOL` and :data:`ORIENTATION_TOL` of it with no joint on a bound: a solution
pressed against a bound is a posture that wants to go past ``joint_margin + HEADROOM``, where the
run's controller, which knows no joint limits, would take the joint toward the
``joint_position_limit`` stop. Its :class:`ReachResult` names those joints.

Mazes (:func:`check_maze`) are checked over every open cell, and refused with the cells out of
reach and the largest cell size whose cells all are in reach; :func:`check_scene` checks the
fixtures of a scene (mazes itself, other fixtures through a callback that names their points).
Everything here is kinematic ground truth for the experiments and the CLI; skills never see it.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import mujoco
import numpy as np
from mujoco import minimize
from numpy.typing import ArrayLike

from tactile_skills.errors import ConfigError
from tactile_skills.geometry.rotations import FloatArray, as_quat, matrix_from_quat, quat_slerp
from tactile_skills.sim.fixtures import Fixture
from tactile_skills.sim.maze import Maze
from tactile_skills.sim.maze_layout import Cell
from tactile_skills.sim.panda import ARM_JOINTS
from tactile_skills.sim.scene import Scene
from tactile_skills.sim.tools import ProbeTool

#: Weight ρ of the orientation error against the position error (m/rad): 1° counts like 1.7 mm.
ORIENTATION_SCALE = 0.1
#: Weight λ of the pull toward the start posture (m/rad); small enough to bias the TCP by < 0.2 mm.
POSTURE_WEIGHT = 1e-3
#: Extra distance to the joint limits (rad) beyond the safety layer's ``joint_margin``: room for the
#: controller's tracking error (a few mm at the TCP move a joint by ~0.01 rad) and posture drift.
HEADROOM = 0.05
#: A solution within these of the point is a reach: TCP position (m) and orientation (rad).
POSITION_TOL = 5e-4
ORIENTATION_TOL = 0.01
#: Steps of the approach from the start pose to a point (see the module docstring).
APPROACH_STEPS = 4
#: Iterations of one least-squares solve (a reachable point takes 4–10).
MAX_ITER = 40
#: A joint within this of its bound (rad) counts as on it.
_ON_BOUND = 1e-6
#: Resolution (m) of the cell size :func:`fitting_cell_size` suggests.
CELL_RESOLUTION = 0.001
#: Cells named in a maze's error line before it only counts the rest.
_CELLS_NAMED = 4


@dataclass(frozen=True)
class TaskPoint:
    """A point the TCP must reach, in one of some orientations.

    Attributes:
        label: what it is, for messages, e.g. ``"cell (3,1)"`` or ``"the gap"``.
        position: TCP position in ``O`` (m), ``(3,)``.
        orientations: TCP orientations in ``O`` (w, x, y, z), each ``(4,)``; any one will do.
        holding: how the tool is held there, for messages, e.g. ``"tool pointing down"``.
    """

    label: str
    position: FloatArray
    orientations: tuple[FloatArray, ...]
    holding: str = "tool pointing down"

    @staticmethod
    def of(label: str, position: ArrayLike, orientations: Sequence[ArrayLike],
           holding: str = "tool pointing down") -> TaskPoint:
        """A task point from array-likes (position (m), unit quaternions (w, x, y, z))."""
        if not orientations:
            raise ValueError(f"task point {label!r} needs at least one orientation")
        p = np.asarray(position, dtype=float).reshape(3)
        return TaskPoint(label, p, tuple(as_quat(q) for q in orientations), holding)


@dataclass(frozen=True)
class ReachResult:
    """The best inverse-kinematics solution found for a :class:`TaskPoint`.

    Attributes:
        point: the task point.
        reachable: the TCP reaches it within :data:`POSITION_TOL` and :data:`ORIENTATION_TOL`
            with no joint on a bound.
        q: the arm's joints of the solution (rad), ``(7,)``.
        position_error: distance of the TCP from the point (m).
        orientation_error: angle between the TCP's and the nearest required orientation (rad).
        joints_on_bound: 1-based numbers of the joints on a bound of :attr:`Reach.lower` /
            :attr:`Reach.upper` in the solution.
    """

    point: TaskPoint
    reachable: bool
    q: FloatArray
    position_error: float
    orientation_error: float
    joints_on_bound: tuple[int, ...]

    @property
    def cost(self) -> float:
        """The task part of the least-squares objective (m²): how far off the solution is."""
        return self.position_error**2 + (ORIENTATION_SCALE * self.orientation_error) ** 2

    def why(self) -> str:
        """Why the point is out of reach, e.g. ``"joint 4 at its limit"`` (for a reachable point:
        the joints nearest their limits need no mention, so this is only meant for misses)."""
        joints = self.joints_on_bound
        if not joints:
            off = f"{1000 * self.position_error:.1f} mm and {math.degrees(self.orientation_error):.1f}°"
            return f"the TCP stays {off} off, no joint at a limit"
        if len(joints) == 1:
            return f"joint {joints[0]} at its limit"
        return f"joints {', '.join(map(str, joints[:-1]))} and {joints[-1]} at their limits"


class Reach:
    """Inverse-kinematics reachability of TCP poses in a scene (see the module docstring).

    Args:
        scene: a compiled scene; only its arm, tool and TCP matter (fixtures do not collide here).
        q0: start posture (rad), ``(7,)``; default the scene's ``robot.q0``.
        joint_margin: distance to the model's joint limits the solution keeps (rad); default the
            scene's ``safety.joint_margin`` plus :data:`HEADROOM`.

    Attributes:
        lower, upper: the joint bounds of every solution (rad), ``(7,)``.
        q0: the start posture (rad), ``(7,)``, inside the bounds.
    """

    def __init__(self, scene: Scene, q0: ArrayLike | None = None, joint_margin: float | None = None) -> None:
        model = scene.model
        self._model = model
        self._data = mujoco.MjData(model)
        self._qadr = np.asarray(scene.arm_qpos)
        self._dof = np.asarray(scene.arm_dof)
        self._site = scene.tcp_site
        margin = scene.config.safety.joint_margin + HEADROOM if joint_margin is None else joint_margin
        limits = model.jnt_range[[model.joint(name).id for name in ARM_JOINTS]]
        self.lower: FloatArray = limits[:, 0] + margin
        self.upper: FloatArray = limits[:, 1] - margin
        start = np.asarray(scene.config.robot.q0 if q0 is None else q0, dtype=float).reshape(7)
        self.q0: FloatArray = np.clip(start, self.lower, self.upper)
        self._jacp = np.zeros((3, model.nv))
        self._jacr = np.zeros((3, model.nv))
        self._quat = np.zeros(4)
        self._rot = np.zeros(9)
        self._dsub = np.zeros((3, 3))
        self._target_p = np.zeros(3)
        self._target_q = np.zeros(4)

    # -- kinematics -----------------------------------------------------------------------

    def tcp_pose(self, q: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """TCP position (m, ``(3,)``) and orientation (w, x, y, z, ``(4,)``) in ``O`` at joints ``q`` (rad)."""
        self._forward(np.asarray(q, dtype=float))
        return self._data.site_xpos[self._site].copy(), self._quat.copy()

    @property
    def start_quat(self) -> FloatArray:
        """TCP orientation at :attr:`q0` (w, x, y, z), ``(4,)``: how the tool is held at the start."""
        return self.tcp_pose(self.q0)[1]

    def holding(self, quat: ArrayLike) -> str:
        """A few words for a TCP orientation: ``"tool pointing down"`` if its z axis is within 5°
        of ``−z``, else the tool's direction."""
        z = matrix_from_quat(as_quat(quat))[:, 2]
        if z[2] < -math.cos(math.radians(5.0)):
            return "tool pointing down"
        return f"tool along ({z[0]:.2f}, {z[1]:.2f}, {z[2]:.2f})"

    def _forward(self, q: FloatArray) -> None:
        d = self._data
        d.qpos[self._qadr] = q
        mujoco.mj_kinematics(self._model, d)
        mujoco.mju_mat2Quat(self._quat, d.site_xmat[self._site])

    # -- the least-squares problem ----------------------------------------------------------

    def _residual(self, x: FloatArray) -> FloatArray:
        """Residuals of the columns of ``x`` (``(7, k)``): ``(13, k)``."""
        out = np.empty((13, x.shape[1]))
        err = np.zeros(3)
        for k in range(x.shape[1]):
            self._forward(x[:, k])
            out[:3, k] = self._data.site_xpos[self._site] - self._target_p
            mujoco.mju_subQuat(err, self._quat, self._target_q)
            out[3:6, k] = ORIENTATION_SCALE * err
            out[6:, k] = POSTURE_WEIGHT * (x[:, k] - self.q0)
        return out

    def _jacobian(self, x: FloatArray, r: FloatArray) -> FloatArray:
        """Jacobian ``∂r/∂q`` at ``x`` (``(7, 1)``): ``(13, 7)``."""
        m, d = self._model, self._data
        self._forward(x[:, 0])
        mujoco.mj_comPos(m, d)
        mujoco.mj_jacSite(m, d, self._jacp, self._jacr, self._site)
        mujoco.mjd_subQuat(self._quat, self._target_q, self._dsub, None)
        mujoco.mju_quat2Mat(self._rot, self._quat)
        # the world angular velocity into the TCP frame, then through the derivative of mju_subQuat
        rot = self._dsub @ self._rot.reshape(3, 3).T @ self._jacr[:, self._dof]
        return np.vstack((self._jacp[:, self._dof], ORIENTATION_SCALE * rot, POSTURE_WEIGHT * np.eye(7)))

    def _solve(self, position: FloatArray, quat: FloatArray, start: FloatArray) -> tuple[FloatArray, float, float]:
        """One bounded solve from ``start``: joints (rad), position (m) and orientation (rad) error."""
        self._target_p[:] = position
        self._target_q[:] = quat
        q, _ = minimize.least_squares(start, self._residual, bounds=[self.lower, self.upper],
                                      jacobian=self._jacobian, max_iter=MAX_ITER,
                                      verbose=minimize.Verbosity.SILENT)
        r = self._residual(q.reshape(7, 1))[:, 0]
        return q, float(np.linalg.norm(r[:3])), float(np.linalg.norm(r[3:6])) / ORIENTATION_SCALE

    # -- task points ------------------------------------------------------------------------

    def _approach(self, position: FloatArray, quat: FloatArray) -> tuple[FloatArray, float, float]:
        """Solve along the approach from the start pose to ``(position, quat)``."""
        p0, quat0 = self.tcp_pose(self.q0)
        q, dp, dr = self.q0, 0.0, 0.0
        for s in np.arange(1, APPROACH_STEPS + 1) / APPROACH_STEPS:
            q, dp, dr = self._solve(p0 + s * (position - p0), quat_slerp(quat0, quat, s), q)
        return q, dp, dr

    def solve(self, point: TaskPoint, warm: ArrayLike | None = None) -> ReachResult:
        """The best solution for ``point``: from ``warm`` (rad, ``(7,)``, e.g. the previous point's
        solution) if given, then along the approach from the start pose, for each of its
        orientations, until one reaches it."""
        starts: list[FloatArray | None] = [None]  # None: the approach from the start pose
        if warm is not None:
            starts.insert(0, np.clip(np.asarray(warm, dtype=float), self.lower, self.upper))
        best: ReachResult | None = None
        for quat in point.orientations:
            for start in starts:
                solved = (self._approach(point.position, quat) if start is None else
                          self._solve(point.position, quat, start))
                result = self._result(point, *solved)
                if result.reachable:
                    return result
                if best is None or result.cost < best.cost:
                    best = result
        assert best is not None
        return best

    def _result(self, point: TaskPoint, q: FloatArray, dp: float, dr: float) -> ReachResult:
        on = tuple(int(j) for j in np.flatnonzero((q <= self.lower + _ON_BOUND) | (q >= self.upper - _ON_BOUND)) + 1)
        ok = dp <= POSITION_TOL and dr <= ORIENTATION_TOL and not on
        return ReachResult(point, ok, q, dp, dr, on)

    def check(self, points: Sequence[TaskPoint], stop_at_first: bool = False) -> list[ReachResult]:
        """Solve ``points`` in order, each warm-started from the last reachable one's solution;
        with ``stop_at_first`` the list ends at the first point out of reach."""
        results: list[ReachResult] = []
        warm: FloatArray | None = None
        for point in points:
            result = self.solve(point, warm)
            results.append(result)
            if result.reachable:
                warm = result.q
            elif stop_at_first:
                break
        return results

    def unreachable(self, points: Sequence[TaskPoint], stop_at_first: bool = False) -> list[ReachResult]:
        """The results of the points of ``points`` out of reach, in order."""
        return [r for r in self.check(points, stop_at_first) if not r.reachable]

    def require(self, points: Sequence[TaskPoint], what: str) -> None:
        """Raise a one-line :class:`ConfigError` naming the first point of ``points`` out of reach.

        ``what`` names the thing the points belong to, e.g. ``"hca_a#1 (hca at …)"``.
        """
        missed = self.unreachable(points, stop_at_first=True)
        if missed:
            first = missed[0]
            p = first.point
            raise ConfigError(f"{what}: {p.label} at ({', '.join(f'{v:.3f}' for v in p.position)}) m is out of the "
                              f"arm's reach ({p.holding}, {first.why()})")


# -- mazes -----------------------------------------------------------------------------------


def maze_points(maze: Maze, quat: ArrayLike, tcp_height: float = 0.0, holding: str = "tool pointing down"
                ) -> list[tuple[Cell, TaskPoint]]:
    """Every open cell of ``maze`` as a task point: the TCP ``tcp_height`` (m) above the cell's
    centre on the floor plate (the tip radius of a stylus whose TCP is its sphere's centre),
    held at orientation ``quat`` (w, x, y, z). In breadth-first order from the start cell, so
    each cell follows one next to it (the warm start of :meth:`Reach.check`)."""
    layout = maze.maze_layout()
    order = [layout.start]
    for cell in order:  # grows while it is walked: breadth-first
        order += [n for n in layout.neighbours(cell) if n not in order]
    up = np.array([0.0, 0.0, tcp_height])
    return [(cell, TaskPoint.of(f"cell ({cell[0]},{cell[1]})", maze.cell_point(layout, cell) + up, [quat], holding))
            for cell in order]


def _maze_misses(reach: Reach, maze: Maze, quat: FloatArray, tcp_height: float, holding: str,
                 stop_at_first: bool) -> list[ReachResult]:
    points = [p for _, p in maze_points(maze, quat, tcp_height, holding)]
    return reach.unreachable(points, stop_at_first)


def fitting_cell_size(reach: Reach, maze: Maze, tcp_height: float = 0.0, quat: ArrayLike | None = None
                      ) -> float | None:
    """The largest cell size (m, a multiple of :data:`CELL_RESOLUTION`, below ``maze.cell_size``)
    at which every cell of ``maze`` is in reach, by bisection with the same check; ``None`` if
    even a cell just wider than the corridor is out of reach. The maze keeps its centre."""
    q = reach.start_quat if quat is None else as_quat(quat)
    holding = reach.holding(q)

    def fits(cell: float) -> bool:
        resized = maze.model_copy(update={"cell_size": cell})
        return not _maze_misses(reach, resized, q, tcp_height, holding, stop_at_first=True)

    step = CELL_RESOLUTION
    lo = (math.floor(maze.corridor_width / step) + 1) * step
    hi = maze.cell_size
    if lo >= hi or not fits(lo):
        return None
    while hi - lo > step / 2:  # invariant: lo fits, hi does not
        mid = (lo + hi) / 2
        lo, hi = (mid, hi) if fits(mid) else (lo, mid)
    size = math.floor(lo / step + 1e-9) * step
    while size > maze.corridor_width and not fits(size):  # rounded down: confirm it fits
        size -= step
    return size if size > maze.corridor_width else None


def check_maze(reach: Reach, maze: Maze, tcp_height: float = 0.0) -> None:
    """Refuse ``maze`` with one line if any open cell is out of reach, held as at the start
    posture (``reach.start_quat``): the cells out of reach, why, and the cell size that fits.

    Raises:
        ConfigError: e.g. ``maze layout FILE: cells (3,1), (4,1), (5,1) are out of the arm's reach
            at cell size 0.05 m (tool pointing down, joint 4 at its limit); a cell size of ≤ 0.044 m
            fits``.
    """
    quat = reach.start_quat
    holding = reach.holding(quat)
    misses = _maze_misses(reach, maze, quat, tcp_height, holding, stop_at_first=False)
    if not misses:
        return
    names = [m.point.label.removeprefix("cell ") for m in misses]
    listed = ", ".join(names[:_CELLS_NAMED])
    if len(names) > _CELLS_NAMED:
        listed += f" … ({len(names)} cells)"
    cells = f"cell {listed} is" if len(names) == 1 else f"cells {listed} are"
    fit = fitting_cell_size(reach, maze, tcp_height, quat)
    hint = (f"a cell size of ≤ {fit:.3f} m fits" if fit is not None else
            "no cell size wider than the corridor fits: move the maze closer to the robot's comfortable workspace")
    raise ConfigError(f"maze layout {maze.maze_layout().source}: {cells} out of the arm's reach at cell size "
                      f"{maze.cell_size:g} m ({holding}, {misses[0].why()}); {hint}")


def tcp_height_over_floor(scene: Scene) -> float:
    """Height (m) of the TCP over a floor the tool's tip touches: the tip radius for a
    :class:`~tactile_skills.sim.tools.ProbeTool` (TCP at its sphere's centre), else 0."""
    tool = scene.config.robot.tool
    return tool.tip_radius if isinstance(tool, ProbeTool) else 0.0


TaskPointsOf = Callable[[Fixture, Reach], Sequence[TaskPoint]]


def check_scene(scene: Scene, task_points: TaskPointsOf | None = None) -> None:
    """Check every fixture of ``scene`` that has task points: mazes over their cells
    (:func:`check_maze`), any other fixture over ``task_points(fixture, reach)`` (e.g. the device
    task points of :func:`tactile_skills.experiments.workcell.device_task_points`).

    Raises:
        ConfigError: one line naming the fixture and its first point out of reach.
    """
    reach = Reach(scene)
    for fixture in scene.config.fixtures:
        if isinstance(fixture, Maze):
            check_maze(reach, fixture, tcp_height_over_floor(scene))
        elif task_points is not None:
            points = task_points(fixture, reach)
            if points:
                reach.require(points, f"fixture {fixture.name} ({fixture.kind})")
