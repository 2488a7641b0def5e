"""The compiled extension basin._core (python/basin_core.cpp): where it is found and whether it
is there. Imported by every module that calls the engine (engine, results, journal), and importing
none of them, so the package has no import circle."""

import importlib
import importlib.util
import os

_core_module = None


def core():
    """The compiled extension: basin._core next to the package (a CMake build's
    build/python/basin/), else the one BASIN_CORE names (that directory, or the .so itself),
    else that of the source tree's default build (build/python/basin/ beside python/).
    Raises ImportError with what to do when there is none."""
    global _core_module
    if _core_module is not None:
        return _core_module
    try:
        _core_module = importlib.import_module("basin._core")
        return _core_module
    except ImportError as first:
        # BASIN_CORE, else the default build of the source tree this package is in
        # (python/basin/ → build/python/basin/, as scripts/build.sh makes it).
        here = os.path.dirname(os.path.abspath(__file__))
        where = os.environ.get("BASIN_CORE", "") or os.path.join(
            here, "..", "..", "build", "python", "basin")
        cand = []
        if os.path.isdir(where):
            cand = [os.path.join(where, f) for f in sorted(os.listdir(where))
                    if f.startswith("_core") and f.endswith(".so")]
        elif where:
            cand = [where]
        for c in cand:
            spec = importlib.util.spec_from_file_location("basin._core", c)
            if spec is None:
                continue
            mod = importlib.util.module_from_spec(spec)
            spec.loader.exec_module(mod)
            _core_module = mod
            return mod
        raise ImportError(
            "basin._core (the compiled engine) is not available: build it with CMake "
            "(pybind11-dev installed; `cmake --build build --target basin_core`) and put "
            "build/python on PYTHONPATH, or set BASIN_CORE to build/python/basin "
            f"({first})") from first


def available():
    try:
        core()
        return True
    except ImportError:
        return False
