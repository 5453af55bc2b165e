"""Which implementation of the hot paths runs: the compiled kernels or their numpy twins.

The rules (`world_service/_kernel.c`) and the learners' hot path (`agent_worker/_tabular.c`)
each have a pure numpy/Python twin (`world_service/_kernel_py.py`, `agent_worker/_tabular_py.py`)
with the same interface and bit-identical results, as msgpack has its fallback.  The twins
run where the kernels could not be built (no C compiler at install time), or everywhere when
IGRL_PURE_PYTHON=1 is set before igrl is imported.
"""

from __future__ import annotations

import importlib
import os
from types import ModuleType

FORCE_VARIABLE = "IGRL_PURE_PYTHON"
COMPILED = "compiled"
PURE = "pure-python"

_loaded: dict[str, str] = {}  # module name -> COMPILED or PURE


def forced_pure() -> bool:
    """IGRL_PURE_PYTHON is set to something other than "", "0", "false" or "no" (in any case)."""
    return os.environ.get(FORCE_VARIABLE, "").strip().lower() not in ("", "0", "false", "no")


def load(compiled: str, pure: str) -> ModuleType:
    """The compiled module `compiled`, or its twin `pure` when it is not built or is refused."""
    if not forced_pure():
        try:
            module = importlib.import_module(compiled)
        except ImportError:
            pass
        else:
            _loaded[compiled] = COMPILED
            return module
    _loaded[compiled] = PURE
    return importlib.import_module(pure)


def active() -> str:
    """COMPILED when every hot path loaded so far is compiled, else PURE (both load at import
    of world_service.engine and agent_worker.learners)."""
    import agent_worker.learners  # noqa: F401  (so that both are loaded)
    import world_service.engine  # noqa: F401

    return COMPILED if all(kind == COMPILED for kind in _loaded.values()) else PURE
