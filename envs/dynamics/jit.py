"""numba's ``njit`` with the settings of the generated dynamics code.

The generated URDF modules (``_generated_urdf_<robot>.py``) decorate their one-state (``_floats``) and batch
(``_batch``) functions with :func:`jit`: compiled to machine code on first call (a few seconds per function and
robot), then cached on disk beside the module (numba's ``cache=True``; a user-wide cache folder where that is not
writable), so later processes load them in milliseconds. ``NUMBA_DISABLE_JIT=1`` in the environment runs the same
functions as plain Python (slower, same results up to the last bits of ``sin``/``cos``).

Settings: no ``fastmath`` (IEEE semantics, no reassociation: the compiled code gives the interpreted code's
results), Python's error model (a division by zero raises ``ZeroDivisionError`` as in plain Python), and the GIL
released (``nogil``) so threads can run batches side by side.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TypeVar

import numba

F = TypeVar("F", bound=Callable)

__all__ = ["jit"]


def jit(fn: F) -> F:
    """``fn`` compiled lazily by ``numba.njit(cache=True, nogil=True)``."""
    return numba.njit(cache=True, nogil=True)(fn)
