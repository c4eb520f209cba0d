"""The one place that decides whether numba is used.

``njit`` is numba's ``njit`` when numba imports (and ``SWISS_SSS_NO_NUMBA`` is unset), otherwise an
identity decorator, so every kernel is also plain Python. Callers that need speed without numba use
the vectorised numpy path next to each kernel instead of the decorated loop.

The JIT cache goes to a writable user folder (``SWISS_SSS_CACHE_DIR``, else the XDG cache), never
next to the sources: inside Blender the installed extension folder may be read-only. It has one
sub-folder per import route (the package name ``profiles`` was imported under: ``profiles``,
``bl_ext.<repo>.swiss_sss.profiles``, the batch script's ``swiss_sss_worktree.profiles``): numba
names a cache entry after the source file alone, and an entry pickles the module names of the
kernels it calls, so a kernel cached under one route could not be loaded under another
(``ModuleNotFoundError: swiss_sss_worktree`` in a plain ``import profiles`` after a batch run).
"""
import os

__all__ = ["njit", "prange", "HAVE_NUMBA", "NUMBA_ERROR"]

ROUTE = __name__.rpartition(".")[0] or "profiles"   # the package name this copy was imported under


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
    def _decorate(function, kwargs):
        """numba.njit with the cache folder of this import route (numba reads config.CACHE_DIR when
        the dispatcher enables caching, i.e. here, at decoration)."""
        config = _numba.core.config
        shared = config.CACHE_DIR
        if shared:
            config.CACHE_DIR = os.path.join(shared, ROUTE)
        try:
            return _numba.njit(**kwargs)(function)
        finally:
            config.CACHE_DIR = shared

    def njit(*args, **kwargs):
        kwargs.setdefault("cache", True)
        kwargs.setdefault("fastmath", False)
        if len(args) == 1 and callable(args[0]):
            return _decorate(args[0], kwargs)
        if args:
            raise TypeError("njit: options as keywords only (kernels compile lazily, without signatures)")
        return lambda function: _decorate(function, kwargs)
    prange = _numba.prange
else:
    njit = _identity_njit
    prange = range
