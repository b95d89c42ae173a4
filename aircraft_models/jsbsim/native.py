"""JSBSim's FDM step and property nodes called from compiled code, past the Python binding.

The binding (``jsbsim._jsbsim``, Cython) costs a Python call for each ``fdm.run()`` and each property read
or write: at a 100 Hz control step on a 200 Hz FDM, two runs, fifteen reads and four writes a step, about
as much as the FDM's own work. The extension exports the C++ methods those calls end in
(``JSBSim::FGFDMExec::Run``, ``SGPropertyNode::getDoubleValue``/``setDoubleValue``), and each wrapper object
holds its C++ object's pointer at a fixed place after the Python object's header, so a compiled loop can make
the same calls itself: :func:`pointers` reads the pointers (the FDM's and the nodes'), :func:`read`,
:func:`write` and :func:`run` call the methods from a kernel (numba intrinsics: the addresses are arguments,
so the kernels stay in numba's disk cache).

This leans on the binding's object layout, so :func:`pointers` takes it only where it is the one it knows
(jsbsim 1.3's on 64-bit CPython: the wrappers' sizes, the exported symbols, the FDM's two pointer fields
agreeing, each node read both ways giving the same value) and answers None otherwise: the loop then calls
through the binding as before.
``HARNESS_JSBSIM_NATIVE=0`` turns it off. A C++ exception cannot cross compiled code: the loop calls
``Run`` only with finite commands and a state inside the envelope (the control step checks both first); the
binding's path (``HARNESS_JSBSIM_NATIVE=0``) turns one into a failed run with JSBSim's message.
"""
from __future__ import annotations

import ctypes
import functools
import os
import sys
from collections.abc import Sequence

import numpy as np
from llvmlite import ir
from numba import types
from numba.extending import intrinsic

from ..jit import kernel

__all__ = ["NATIVE_ENV", "pointers", "read", "write", "run"]

NATIVE_ENV = "HARNESS_JSBSIM_NATIVE"
# the exported methods (Itanium C++ ABI names): bool FGFDMExec::Run(), double SGPropertyNode::getDoubleValue()
# const, bool SGPropertyNode::setDoubleValue(double)
_SYMBOLS = ("_ZN6JSBSim9FGFDMExec3RunEv", "_ZNK14SGPropertyNode14getDoubleValueEv",
            "_ZN14SGPropertyNode14setDoubleValueEd")
# jsbsim 1.3's wrappers: FGFDMExec is the object header, FGJSBBase's baseptr, its own thisptr and a dict (40
# bytes); FGPropertyNode the header, Cython's vtable and an SGSharedPtr (one raw pointer) (32 bytes)
_FDM_SIZE, _FDM_BASEPTR, _FDM_THISPTR = 40, 16, 24
_NODE_SIZE, _NODE_PTR = 32, 24
# the layout of the pointer table a kernel takes: the three methods, the FDM, then the nodes read, then written
P_RUN, P_GET, P_SET, P_FDM, P_NODES = range(5)


def _word(obj: object, offset: int) -> int:
    return ctypes.c_void_p.from_address(id(obj) + offset).value or 0


@functools.cache
def _method_addresses() -> tuple[int, ...] | None:
    """The addresses of :data:`_SYMBOLS` in the binding's extension, or None where it does not export them."""
    try:
        import jsbsim._jsbsim as ext

        lib = ctypes.CDLL(ext.__file__)  # the module already loaded: the same library
        found = tuple(ctypes.cast(getattr(lib, name), ctypes.c_void_p).value or 0 for name in _SYMBOLS)
    except (ImportError, OSError, AttributeError):
        return None
    return found if all(found) else None


def pointers(fdm: object, reads: Sequence[object], writes: Sequence[object]) -> np.ndarray | None:
    """The pointer table of ``fdm`` (a ``jsbsim.FGFDMExec``) and its property nodes ``reads`` and ``writes``
    (``FGPropertyNode``) for :func:`read`, :func:`write` and :func:`run`, or None where this binding's layout
    is not the one known here (see the module docstring) or ``HARNESS_JSBSIM_NATIVE=0``.

    The table holds addresses, not references: the caller keeps ``fdm`` and the nodes alive while a kernel
    uses it."""
    if os.environ.get(NATIVE_ENV, "1") == "0":
        return None
    import jsbsim

    methods = _method_addresses()
    nodes = [*reads, *writes]
    # CPython (an object's id is its address) on a 64-bit machine (the offsets above)
    if (sys.implementation.name != "cpython" or ctypes.sizeof(ctypes.c_void_p) != 8
            or methods is None or type(fdm) is not jsbsim.FGFDMExec or type(fdm).__basicsize__ != _FDM_SIZE
            or any(type(n) is not jsbsim.FGPropertyNode or type(n).__basicsize__ != _NODE_SIZE for n in nodes)):
        return None
    this = _word(fdm, _FDM_THISPTR)
    if not this or this != _word(fdm, _FDM_BASEPTR):
        return None
    table = np.array([*methods, this, *(_word(n, _NODE_PTR) for n in nodes)], np.int64)
    if not table[P_NODES:].all():
        return None
    got = np.empty(len(nodes))
    read(table, got, 0, len(nodes))
    want = np.array([n.get_double_value() for n in nodes])  # type: ignore[attr-defined]
    if not np.array_equal(got, want, equal_nan=True):
        return None
    return table


@intrinsic
def _call_run(typingctx, fn, this):
    """``bool fn(this)``, ``fn`` and ``this`` addresses."""
    def codegen(context, builder, signature, args):
        i8p = ir.IntType(8).as_pointer()
        f = builder.inttoptr(args[0], ir.FunctionType(ir.IntType(8), [i8p]).as_pointer())
        r = builder.call(f, [builder.inttoptr(args[1], i8p)])
        return builder.icmp_unsigned("!=", r, ir.Constant(ir.IntType(8), 0))
    return types.boolean(types.int64, types.int64), codegen


@intrinsic
def _call_get(typingctx, fn, this):
    """``double fn(this)``."""
    def codegen(context, builder, signature, args):
        i8p = ir.IntType(8).as_pointer()
        f = builder.inttoptr(args[0], ir.FunctionType(ir.DoubleType(), [i8p]).as_pointer())
        return builder.call(f, [builder.inttoptr(args[1], i8p)])
    return types.float64(types.int64, types.int64), codegen


@intrinsic
def _call_set(typingctx, fn, this, value):
    """``bool fn(this, value)``, the answer dropped."""
    def codegen(context, builder, signature, args):
        i8p = ir.IntType(8).as_pointer()
        f = builder.inttoptr(args[0], ir.FunctionType(ir.IntType(8), [i8p, ir.DoubleType()]).as_pointer())
        builder.call(f, [builder.inttoptr(args[1], i8p), args[2]])
        return context.get_dummy_value()
    return types.none(types.int64, types.int64, types.float64), codegen


@kernel
def read(table, s, at, count):
    """The first ``count`` nodes of ``table`` read into ``s[at:at + count]``."""
    for i in range(count):
        s[at + i] = _call_get(table[P_GET], table[P_NODES + i])


@kernel
def write(table, s, at, first, count):
    """``s[at:at + count]`` written to the ``count`` nodes of ``table`` from node ``first`` on."""
    for i in range(count):
        _call_set(table[P_SET], table[P_NODES + first + i], s[at + i])


@kernel
def run(table):
    """One FDM step (``fdm.run()``): False when JSBSim ends the simulation."""
    return _call_run(table[P_RUN], table[P_FDM])
