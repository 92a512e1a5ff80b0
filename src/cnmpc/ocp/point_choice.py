"""A cloud's obstacle slots chosen along a plan in C (``point_choice.c``), for the controller's
usual step in one C call (``control/usual_step.py``).

With more obstacle points than slots, each step gives every test point its K nearest over
the plan shifted (``Transcription.pack_params`` with ``predicted_points``), and after the
solve chooses again along the new plan: the step is solved again when the slots changed and
the new plan does not keep clear of them (``control/slot_check.py``). In Python
that is the test points' mapped kinematics, the choice's call and NumPy's packing, twice a
step, then the comparison: 0.17–0.25 ms a step on the bench's clouds (docs/solvers-history.md). Here
all of it runs in C on the generated kinematics and the point-distance kernel's choice
(:func:`~cnmpc.ocp.point_distances.nearest_k` in C), with the same values. Built on first
use with the C compiler (cached, :mod:`cnmpc.native_build`); without one the controller
chooses in Python.
"""

from __future__ import annotations

import ctypes
import functools
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from cnmpc import c_struct, native_build
from cnmpc.native_clock import NativeClock, timed
from cnmpc.ocp import point_distances
from cnmpc.ocp.obstacles import Obstacles
from cnmpc.solvers.codegen_entry import CodegenEntry

if TYPE_CHECKING:
    from cnmpc.ocp.transcription import Transcription

SOURCE = Path(__file__).with_name("point_choice.c")
#: The packing and the clearances are NumPy's bits.
FLAGS = native_build.SAME_BITS_FLAGS
_INT = ctypes.c_int


class _Call(ctypes.Structure):  # point_choice_t: its fields read from the C typedef
    _fields_ = c_struct.struct_fields(SOURCE, "point_choice_t")


_SIGNATURES: native_build.Signatures = {
    "cnmpc_point_choice_pack": (_INT, [ctypes.POINTER(_Call)]),
    "cnmpc_point_choice_missed": (_INT, [ctypes.POINTER(_Call)]),
    "cnmpc_point_choice_keep": (_INT, [ctypes.POINTER(_Call)]),
}


@functools.cache
def library(compiler: str = "gcc") -> ctypes.CDLL | None:
    """The compiled choice, or ``None`` without a working C compiler."""
    return native_build.optional_library(
        SOURCE, "point_choice", FLAGS, _SIGNATURES, compiler=compiler, what="the point choice"
    )


class PointChoice:
    """The K nearest of m > K obstacle points per test point along h configurations of n
    joints, written into ``block`` (the obstacle parameters, ``Transcription.params.obstacles``
    of the parameter vector: a view that C writes through).

    Args:
        positions: the compiled test-point kinematics ``q -> P (3 × nR)`` (its C entry point).
        tr: the transcription: its joints, its N + 1 configurations along a plan, its slots
            per test point (K) and its sample time (between stages) [s].
        d_min: the test points' minimum distances (nR,) [m].
        barrier: the minimum distances a new slot must keep clear of the plan in the cost
            modes (``slot_check.SLOT_BARRIER_CLEARANCE``), 0 in the constraint mode.
        tol: the clearance the plan may lack [m].
        block: where the slots go (nR·k·7,), contiguous.
        lib, nearest: this module's and :mod:`.point_distances`' kernels (not ``None``).
        clock: times the C calls (optional).
    """

    def __init__(
        self,
        positions: CodegenEntry,
        tr: Transcription,
        d_min: np.ndarray,
        barrier: float,
        tol: float,
        block: np.ndarray,
        lib: ctypes.CDLL,
        nearest: ctypes.CDLL,
        clock: NativeClock | None = None,
    ) -> None:
        nr, k, h, n = len(d_min), tr.params.slots, tr.N + 1, tr.problem.robot.n_joints
        if nr != tr.params.n_points:
            raise ValueError(f"{nr} minimum distances for {tr.params.n_points} test points")
        if block.shape != (nr * k * 7,) or not block.flags.c_contiguous:
            raise ValueError(f"the slots' block must be contiguous ({nr * k * 7},)")
        self.Q = np.zeros((h, n))  # what the caller sets: the plan's configurations
        self._P = np.zeros((h, nr, 3))
        self._idx = np.zeros((nr, k), dtype=np.int64)
        self._fresh = np.zeros(nr * k * 7)
        self._d_min = np.ascontiguousarray(d_min, dtype=float).copy()
        # The points (and velocities) C reads: copied in, grown when a cloud outgrows them,
        # so that their addresses are set again only then (``ndarray.ctypes`` costs ~2 µs).
        self._O = self._V = np.zeros((0, 3))
        self._has_vel = False
        self._keep = (positions, block, nearest)  # alive while C holds their addresses
        self.block, self.k = block, k
        self._call = _Call(
            *positions.addresses, n, h, nr, k,
            self.Q.ctypes.data, self._P.ctypes.data,
            native_build.address(nearest.cnmpc_nearest_k), 0, None, None, tr.problem.Ts,
            self._idx.ctypes.data, block.ctypes.data, self._fresh.ctypes.data,
            self._d_min.ctypes.data, barrier, tol,
        )  # fmt: skip
        self._ref = ctypes.byref(self._call)
        self._lib = lib
        self._raw_pack, self._raw_missed = (
            lib.cnmpc_point_choice_pack,
            lib.cnmpc_point_choice_missed,
        )
        self._pack, self._missed = timed(self._raw_pack, clock), timed(self._raw_missed, clock)

    def set_points(self, obstacles: Obstacles) -> None:
        """The points to choose from, more than :attr:`k` (copied, kept until the next
        call)."""
        m = len(obstacles)
        if m <= self.k:
            raise ValueError(f"{m} obstacle points for {self.k} slots: every point has a slot")
        vel = obstacles.velocities
        has_vel, call = vel is not None, self._call
        grown = m > len(self._O)
        if grown:  # room for twice as many, so that a growing cloud seldom moves
            self._O, self._V = np.zeros((2 * m, 3)), np.zeros((2 * m, 3))
            call.O = self._O.ctypes.data
        if grown or has_vel != self._has_vel:
            call.V = self._V.ctypes.data if has_vel else None
            self._has_vel = has_vel
        np.copyto(self._O[:m], obstacles.points)
        if has_vel:
            np.copyto(self._V[:m], vel)
        call.m = m

    @property
    def pack_entry(self) -> native_build.KernelEntry:
        """:meth:`pack` for a caller in C (inputs: :attr:`Q`; output: the block)."""
        return self._entry(self._raw_pack)

    @property
    def missed_entry(self) -> native_build.KernelEntry:
        """:meth:`missed` for a caller in C (inputs: :attr:`Q`; its result: 1 missed, 0 not,
        -1 out of memory, -2 the kinematics' evaluation failed)."""
        return self._entry(self._raw_missed)

    @property
    def keep_entry(self) -> native_build.KernelEntry:
        """:meth:`keep` for a caller in C."""
        return self._entry(self._lib.cnmpc_point_choice_keep)

    def _entry(self, fn: object) -> native_build.KernelEntry:
        call = ctypes.addressof(self._call)
        return native_build.KernelEntry(native_build.address(fn), call, self.Q, self.block)

    def pack(self, Q: np.ndarray) -> None:
        """Each test point's k nearest points along the configurations ``Q`` (h, n) [rad or
        m], into the block: ``write_slots`` on the test points along ``Q``."""
        self.Q[:] = Q
        _raise_on(self._pack(self._ref))

    def missed(self, Q: np.ndarray) -> bool:
        """Whether the slots chosen again along ``Q`` (h, n), a solved plan, differ from the
        block's and come nearer than the plan keeps clear; if not, the block takes them."""
        self.Q[:] = Q
        out = self._missed(self._ref)
        _raise_on(out)
        return bool(out)

    def keep(self) -> None:
        """The slots the last :meth:`missed` chose into the block, where it returned ``True``:
        the step is solved again with them."""
        self._lib.cnmpc_point_choice_keep(self._ref)


def _raise_on(code: int) -> None:
    if code == -2:
        raise RuntimeError("evaluating the test points' kinematics failed")
    if code == -1:
        raise MemoryError("point distances: out of memory")


def point_choice(
    positions: CodegenEntry | None,
    tr: Transcription,
    d_min: np.ndarray,
    barrier: float,
    tol: float,
    block: np.ndarray,
    clock: NativeClock | None = None,
) -> PointChoice | None:
    """The choice in C where the test points' kinematics are compiled and there are slots to
    choose; ``None`` where not (no test points or slots, interpreted kinematics, no C
    compiler)."""
    if positions is None or not len(d_min) or not tr.params.n_points or not tr.params.slots:
        return None
    lib, nearest = library(), point_distances.library()
    if lib is None or nearest is None:
        return None
    return PointChoice(positions, tr, d_min, barrier, tol, block, lib, nearest, clock)
