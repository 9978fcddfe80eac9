"""The numpy forms of the backends' state mappings, kept only as oracles of ``tests/test_state_kernels.py``.

Each is the mapping as it was written before its kernel (:mod:`tactile_skills.robot.state_kernels`):
:class:`NumpyMujocoRead` is ``MujocoRobot.read`` (MuJoCo's ``mj_jacSite``, ``mj_fullM``,
``mj_solveM`` and ``mju_mat2Quat``, LAPACK for ``Λ``, numpy for the rest), :func:`numpy_franka_fill`
the post-processing of ``FrankaRobot._fill`` after the ``struct`` packs on a raw buffer (so a test can
put NaN anywhere), and :class:`NumpyFrankaMap` the whole old ``_fill``, verbatim, for
``benchmarks/before_after.py``. Not imported by the package.
"""

from __future__ import annotations

import struct
from typing import Any

import mujoco
import numpy as np

from tactile_skills.geometry.frames import cross_into
from tactile_skills.geometry.rotations import FloatArray
from tactile_skills.robot.dynamics import mass_inverse_jacobian_into, task_space_inertia_into
from tactile_skills.robot.state import N_JOINTS, RobotState
from tactile_skills.sim.mujoco_robot import MujocoRobot


class NumpyMujocoRead:
    """``MujocoRobot.read`` before its kernel, filling its own :class:`RobotState` from ``robot``."""

    def __init__(self, robot: MujocoRobot) -> None:
        self.robot = robot
        self.state = RobotState()
        nv = robot.model.nv
        self._J_full = np.zeros((6, nv))
        self._jacp = self._J_full[:3]
        self._jacr = self._J_full[3:]
        self._MinvJT_full = np.zeros((6, nv))
        self._A = np.zeros((6, 6))
        self._M_full = np.zeros((nv, nv))
        self._w = np.zeros(6)
        self._c3 = np.zeros(3)

    def read(self) -> RobotState:
        robot = self.robot
        m, d, st = robot.model, robot.data, self.state
        n = N_JOINTS
        st.t = d.time
        st.q[:] = d.qpos[:n]
        st.dq[:] = d.qvel[:n]
        site = robot.scene.tcp_site
        xmat = d.site_xmat[site]
        st.p[:] = d.site_xpos[site]
        st.R[:] = xmat.reshape(3, 3)
        mujoco.mju_mat2Quat(st.quat, xmat)
        mujoco.mj_jacSite(m, d, self._jacp, self._jacr, site)
        J = st.J
        J[:] = self._J_full[:, :n]
        np.dot(J, st.dq, out=st.twist)
        mujoco.mj_fullM(m, d, self._M_full)
        st.M[:] = self._M_full[:n, :n]
        mujoco.mj_solveM(m, d, self._MinvJT_full, self._J_full)
        st.M_inv_JT[:] = self._MinvJT_full[:, :n].T
        task_space_inertia_into(st.Lambda, J, st.M_inv_JT, self._A)
        np.subtract(d.qfrc_bias[:n], d.qfrc_gravcomp[:n], out=st.coriolis)
        tau_ext = st.tau_ext
        tau_ext[:] = robot._tau_sensor.value
        np.dot(st.M_inv_JT.T, tau_ext, out=self._w)
        np.dot(st.Lambda, self._w, out=st.wrench_ext_O)
        np.matmul(st.wrench_ext_O.reshape(2, 3), st.R, out=st.wrench_ext_tcp.reshape(2, 3))
        if robot.scene.ft_sensor_adr is not None:
            ft, out = robot._ft_sensor.value, st.wrench_ft_tcp
            out[:3] = ft[:3]
            out[3:] = ft[3:] - cross_into(self._c3, robot._tcp_offset_flange, ft[:3])
        fingers = robot.scene.finger_qpos
        st.gripper_width = d.qpos[fingers[0]] + d.qpos[fingers[1]]
        return st


def col_major_into(out: FloatArray, flat: FloatArray) -> FloatArray:
    out.T.flat[:] = flat
    return out


def numpy_franka_fill(st: RobotState, raw: FloatArray) -> None:
    """``FrankaRobot._fill`` after the packs, in numpy: ``st`` holds libfranka's ``q``, ``q̇``,
    ``tau_ext_hat_filtered`` and both wrenches; ``raw`` the column-major ``O_T_EE``, zero
    Jacobian, mass matrix and Coriolis (16 + 42 + 49 + 7)."""
    n = N_JOINTS
    np.negative(st.tau_ext, out=st.tau_ext)
    np.negative(st.wrench_ext_O, out=st.wrench_ext_O)
    np.negative(st.wrench_ext_tcp, out=st.wrench_ext_tcp)
    T = col_major_into(np.zeros((4, 4)), raw[:16])
    st.R[:] = T[:3, :3]
    st.p[:] = T[:3, 3]
    col_major_into(st.J, raw[16:16 + 6 * n])
    col_major_into(st.M, raw[16 + 6 * n:16 + 6 * n + n * n])
    st.coriolis[:] = raw[16 + 6 * n + n * n:]
    mujoco.mju_mat2Quat(st.quat, np.ascontiguousarray(st.R).reshape(-1))
    np.dot(st.J, st.dq, out=st.twist)
    MinvJT = np.zeros((n, 6), order="F")
    mass_inverse_jacobian_into(MinvJT, st.M, st.J)
    st.M_inv_JT[:] = MinvJT
    task_space_inertia_into(st.Lambda, st.J, st.M_inv_JT, np.zeros((6, 6)))


# --- FrankaRobot._fill before its kernel, verbatim (the before/after benchmark's "before") --------

_JOINTS_PACK = struct.Struct(f"{3 * N_JOINTS}d")
_JOINTS_OFFSET = 8 * RobotState.span("q", "dq", "tau_ext").start
_WRENCH_PACK = struct.Struct("12d")
_WRENCH_OFFSET = 8 * RobotState.span("wrench_ext_O", "wrench_ext_tcp").start
_RAW_T, _RAW_J, _RAW_M, _RAW_C, _RAW_END = np.cumsum([0, 16, 6 * N_JOINTS, N_JOINTS**2, N_JOINTS])
_MODEL_PACK = struct.Struct(f"{_RAW_END}d")


def _col_major_order(rows: int, cols: int, start: int) -> np.ndarray:
    return start + np.arange(rows * cols).reshape(cols, rows).T.reshape(-1)


_MODEL_ORDER = np.concatenate([
    _col_major_order(4, 4, _RAW_T).reshape(4, 4)[:3, :3].reshape(-1),
    _col_major_order(6, N_JOINTS, _RAW_J),
    _col_major_order(N_JOINTS, N_JOINTS, _RAW_M),
    np.arange(_RAW_C, _RAW_END),
])
_DYN_R, _DYN_J, _DYN_M, _DYN_C = np.cumsum([0, 9, 6 * N_JOINTS, N_JOINTS**2])
_POSITION_ORDER = _RAW_T + np.array([12, 13, 14])


class NumpyFrankaMap:
    """``FrankaRobot._fill`` as it was: ``struct`` packs, one ``take`` permutation, numpy and LAPACK."""

    def __init__(self) -> None:
        self.state = st = RobotState()
        self._raw = np.zeros(_RAW_END)
        dyn = self._dyn = np.zeros(len(_MODEL_ORDER))
        st.R, st.J = dyn[_DYN_R:_DYN_J].reshape(3, 3), dyn[_DYN_J:_DYN_M].reshape(6, N_JOINTS)
        st.M, st.coriolis = dyn[_DYN_M:_DYN_C].reshape(N_JOINTS, N_JOINTS), dyn[_DYN_C:]
        self._R_flat = dyn[_DYN_R:_DYN_J]
        st.M_inv_JT = np.zeros((N_JOINTS, 6), order="F")
        self._A = np.zeros((6, 6))
        self._wrenches = st.packed[RobotState.span("wrench_ext_O", "wrench_ext_tcp")]
        self._state_bytes, self._raw_bytes = st.packed.data, self._raw.data
        self._t_origin: float | None = None

    def fill(self, s: Any, m: Any) -> RobotState:
        st = self.state
        now = s.time.to_sec()
        if self._t_origin is None:
            self._t_origin = now
        st.t = now - self._t_origin
        buf = self._state_bytes
        _JOINTS_PACK.pack_into(buf, _JOINTS_OFFSET, *s.q, *s.dq, *s.tau_ext_hat_filtered)
        _WRENCH_PACK.pack_into(buf, _WRENCH_OFFSET, *s.O_F_ext_hat_K, *s.K_F_ext_hat_K)
        np.negative(st.tau_ext, out=st.tau_ext)
        np.negative(self._wrenches, out=self._wrenches)
        _MODEL_PACK.pack_into(self._raw_bytes, 0, *s.O_T_EE, *m.zero_jacobian(s), *m.mass(s), *m.coriolis(s))
        self._raw.take(_MODEL_ORDER, out=self._dyn)
        self._raw.take(_POSITION_ORDER, out=st.p)
        mujoco.mju_mat2Quat(st.quat, self._R_flat)
        np.dot(st.J, st.dq, out=st.twist)
        mass_inverse_jacobian_into(st.M_inv_JT, st.M, st.J)
        task_space_inertia_into(st.Lambda, st.J, st.M_inv_JT, self._A)
        return st
