"""The one place that decides whether numba is used.

``njit`` is numba's ``njit`` when numba imports (and ``SWISS_SSS_NO_NUMBA`` is unset), otherwise an
identity decorator, so every kernel is also plain Python. Callers that need speed without numba use
the vectorised numpy path next to each kernel instead of the decorated loop.

The JIT cache goes to a writable user folder (``SWISS_SSS_CACHE_DIR``, else the XDG cache), never
next to the sources: inside Blender the installed extension folder may be read-only.
"""
import os

__all__ = ["njit", "prange", "HAVE_NUMBA", "NUMBA_ERROR"]


def _user_cache_dir():
    base = os.environ.get("SWISS_SSS_CACHE_DIR")
    if not base:
        root = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
        base = os.path.join(root, "swiss_sss")
    return os.path.join(base, "numba")


def _identity_njit(*args, **kwargs):
    if len(args) == 1 and callable(args[0]) and not kwargs:
        return args[0]
    return lambda func: func


NUMBA_ERROR = None
if os.environ.get("SWISS_SSS_NO_NUMBA", "") not in ("", "0"):
    HAVE_NUMBA = False
    NUMBA_ERROR = "disabled by SWISS_SSS_NO_NUMBA"
else:
    os.environ.setdefault("NUMBA_CACHE_DIR", _user_cache_dir())
    try:
        import numba as _numba
        HAVE_NUMBA = True
    except Exception as exc:  # ImportError, or a broken llvmlite binary on an odd platform
        HAVE_NUMBA = False
        NUMBA_ERROR = f"{type(exc).__name__}: {exc}"

if HAVE_NUMBA:
    def njit(*args, **kwargs):
        kwargs.setdefault("cache", True)
        kwargs.setdefault("fastmath", False)
        if len(args) == 1 and callable(args[0]):
            return _numba.njit(**kwargs)(args[0])
        return _numba.njit(*args, **kwargs)
    prange = _numba.prange
else:
    njit = _identity_njit
    prange = range
