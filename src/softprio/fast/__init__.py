"""The compiled control tick (Numba); same results as the reference path, ~10× faster."""

from softprio.errors import NotCompilableError
from softprio.fast.controller import CompiledController, compile_controller, fast_controller

__all__ = ["CompiledController", "NotCompilableError", "compile_controller", "fast_controller"]
