"""The collision slots chosen along a plan in C (``slot_choice.c``), for the controller's usual
step in one C call (``control/usual_step.py``).

Where a robot has more sphere pairs (or spheres near a primitive) than slots, each step
chooses the nearest over the plan (:meth:`~cnmpc.ocp.collision_slots.CollisionSlots.pack`),
and after the solve checks that none left out comes too near along the new plan
(:meth:`~cnmpc.ocp.collision_slots.CollisionSlots.missed`). In Python that is the clearances'
mapped call and a dozen NumPy reductions, twice a step: on panda-self-collision about 40 µs
(docs/solvers-history.md). Here both run in C on the generated clearances, with the same values and
the same choice (ties to the lower index, as :func:`~cnmpc.ocp.collision_slots.nearest`).
Built on first use with the C compiler (cached, :mod:`cnmpc.native_build`); without one the
controller chooses in Python.
"""

from __future__ import annotations

import ctypes
import functools
from pathlib import Path

import numpy as np

from cnmpc import c_struct, native_build
from cnmpc.native_clock import NativeClock, timed
from cnmpc.ocp.collision_slots import MISSED_TOLERANCE, PARK_R, CollisionSlots
from cnmpc.solvers.codegen_entry import CodegenEntry

SOURCE = Path(__file__).with_name("slot_choice.c")
#: The choice and the slots' values are NumPy's bits.
FLAGS = native_build.SAME_BITS_FLAGS
_INT = ctypes.c_int


class _Call(ctypes.Structure):  # slot_choice_t: its fields read from the C typedef
    _fields_ = c_struct.struct_fields(SOURCE, "slot_choice_t")


_SIGNATURES: native_build.Signatures = {
    "cnmpc_slot_choice_pack": (_INT, [ctypes.POINTER(_Call)]),
    "cnmpc_slot_choice_missed": (_INT, [ctypes.POINTER(_Call)]),
}


@functools.cache
def library(compiler: str = "gcc") -> ctypes.CDLL | None:
    """The compiled choice, or ``None`` without a working C compiler."""
    return native_build.optional_library(
        SOURCE, "slot_choice", FLAGS, _SIGNATURES, compiler=compiler, what="the slot choice"
    )


class SlotChoice:
    """``slots``' choice along h configurations of n joints, written into ``block`` (the
    collision parameters, ``Transcription.params.collision`` of the parameter vector: a view
    that C writes through).

    Args:
        slots: the problem's collision slots (:attr:`CollisionSlots.needs_prediction`).
        clearances: the compiled ``slots.bodies.clearances_fun`` (its C entry point).
        h: configurations along a plan (N + 1).
        block: where the slots go (``slots.size``,), contiguous.
        lib: :func:`library`'s kernels (not ``None``).
        clock: times the C calls (optional).
    """

    def __init__(
        self,
        slots: CollisionSlots,
        clearances: CodegenEntry,
        h: int,
        block: np.ndarray,
        lib: ctypes.CDLL,
        clock: NativeClock | None = None,
    ) -> None:
        b = slots.bodies
        if block.shape != (slots.size,) or not block.flags.c_contiguous:
            raise ValueError(f"the slots' block must be contiguous ({slots.size},)")
        n = slots.home.size
        n_ex = b.clearances_fun.nnz_out(0)
        n_pairs, ms = len(b.pairs), len(b.scene_bodies)
        self.Q = np.zeros((h, n))  # what the caller sets: the plan's configurations
        self._E, self._worst = np.zeros((h, n_ex)), np.zeros(n_ex)
        self._pairs = np.ascontiguousarray(slots.pair_table, dtype=float)
        self._bodies = np.ascontiguousarray(b.scene_bodies, dtype=np.int64)
        self._scene = np.ascontiguousarray(slots.scene_table, dtype=float)
        self._chosen = np.zeros(slots.n_self + slots.n_prims * slots.n_scene, dtype=np.intc)
        self._n_chosen = np.zeros(1 + slots.n_prims, dtype=np.intc)
        self._mark = np.zeros(max(n_pairs, ms, 1), dtype=np.int8)
        self._keep = (clearances, block)  # alive while C holds their addresses
        self.block = block
        self._call = _Call(
            *clearances.addresses, n, h, n_ex,
            self.Q.ctypes.data, self._E.ctypes.data, self._worst.ctypes.data,
            n_pairs, slots.n_self, slots.self_width, self._pairs.ctypes.data,
            slots.n_prims, ms, slots.n_scene, slots.scene_width,
            self._bodies.ctypes.data, self._scene.ctypes.data, PARK_R,
            block.ctypes.data, self._chosen.ctypes.data, self._n_chosen.ctypes.data,
            self._mark.ctypes.data, MISSED_TOLERANCE,
        )  # fmt: skip
        self._ref = ctypes.byref(self._call)
        self._raw_pack, self._raw_missed = lib.cnmpc_slot_choice_pack, lib.cnmpc_slot_choice_missed
        self._pack, self._missed = timed(self._raw_pack, clock), timed(self._raw_missed, clock)

    @property
    def pack_entry(self) -> native_build.KernelEntry:
        """:meth:`pack` for a caller in C (inputs: :attr:`Q`; output: the block)."""
        return self._entry(self._raw_pack)

    @property
    def missed_entry(self) -> native_build.KernelEntry:
        """:meth:`missed` for a caller in C (inputs: :attr:`Q`; its result: 1 missed, 0 not,
        -2 the clearances' evaluation failed)."""
        return self._entry(self._raw_missed)

    def _entry(self, fn: object) -> native_build.KernelEntry:
        call = ctypes.addressof(self._call)
        return native_build.KernelEntry(native_build.address(fn), call, self.Q, self.block)

    def pack(self, Q: np.ndarray) -> None:
        """The slots nearest along the configurations ``Q`` (h, n) [rad or m], into the
        block: ``CollisionSlots.pack(block, bodies.clearances_along(Q))``."""
        self.Q[:] = Q
        if self._pack(self._ref) != 0:
            raise RuntimeError("evaluating the sphere clearances failed")

    def missed(self, Q: np.ndarray) -> bool:
        """Whether a candidate left out of the last :meth:`pack`'s slots comes nearer than its
        distance (by ``MISSED_TOLERANCE``) along ``Q`` (h, n): ``CollisionSlots.missed``."""
        self.Q[:] = Q
        out = self._missed(self._ref)
        if out < 0:
            raise RuntimeError("evaluating the sphere clearances failed")
        return bool(out)


def slot_choice(
    slots: CollisionSlots | None,
    clearances: CodegenEntry | None,
    h: int,
    block: np.ndarray,
    clock: NativeClock | None = None,
) -> SlotChoice | None:
    """The choice in C where ``slots`` choose along a plan and their clearances are compiled;
    ``None`` where not (nothing to choose, interpreted clearances, no C compiler)."""
    if slots is None or not slots.needs_prediction or clearances is None:
        return None
    lib = library()
    if lib is None:
        return None
    return SlotChoice(slots, clearances, h, block, lib, clock)
