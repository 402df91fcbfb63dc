"""Trace diffrax so that its compiled programs can go into JAX's persistent compilation cache.

`diffrax.diffeqsolve` checks its arguments with `equinox.internal.error_if`: that dt0 has the
sign of t1 - t0 and that the saved instants increase and lie in [t0, t1]. When those values are
traced (the Monte Carlo's speed and crossing duration are, so that every speed shares one
compiled kernel; the saved instants are inside any jit), equinox compiles each check to a
`lax.cond` whose error branch is a host callback (`jax.pure_callback`), and JAX 0.10 refuses to
write any program with a host callback to its persistent cache ("Not writing persistent cache
entry ... because it uses host callbacks"; lifted by jax-ml/jax PR 38405, in JAX releases that
need Python >= 3.12). Every process would then compile each crossing kernel anew (about a minute).

railjax builds those arguments itself and validates them before tracing (duration > 0, dt0 > 0,
the instants are increasing fractions of [0, duration]), so the checks cannot fail. Inside
`deferred_checks_as_nan()` diffrax's three checks use equinox's own "nan" mode (what
`EQX_ON_ERROR=nan` selects globally): a failed check would substitute NaN, which railjax reports
as a non-finite run, and the program has no callback. Only diffrax's `_integrate` module sees the
change, only while the block runs (i.e. while railjax traces a solve), and no other equinox user
is affected. `tests/test_montecarlo.py` holds that the Monte-Carlo kernel has no host callback.
"""

from __future__ import annotations

import contextlib
import threading

_LOCK = threading.RLock()


class _NanChecks:
    """`equinox.internal` as diffrax._integrate sees it, with error_if in "nan" mode."""

    def __init__(self, module):
        self._module = module

    def __getattr__(self, name):
        return getattr(self._module, name)

    def error_if(self, x, pred, msg, **kwargs):
        kwargs.setdefault("on_error", "nan")
        return self._module.error_if(x, pred, msg, **kwargs)

    def branched_error_if(self, x, pred, index, msgs, **kwargs):
        kwargs.setdefault("on_error", "nan")
        return self._module.branched_error_if(x, pred, index, msgs, **kwargs)


@contextlib.contextmanager
def deferred_checks_as_nan():
    """While the block runs, diffrax.diffeqsolve's argument checks compile without host callbacks."""
    try:
        from diffrax import _integrate

        original = _integrate.eqxi
    except (ImportError, AttributeError):  # another diffrax layout: trace as is (correct, only not cacheable;
        yield  # tests/test_compilation_cache.py then fails and says so)
        return
    with _LOCK:
        if isinstance(original, _NanChecks):  # nested: already in effect
            yield
            return
        _integrate.eqxi = _NanChecks(original)
        try:
            yield
        finally:
            _integrate.eqxi = original


def use_persistent_cache() -> str | None:
    """Point JAX's persistent compilation cache at the user's cache directory (the CLI calls this).

    $XDG_CACHE_HOME/railjax/jax, or ~/.cache/railjax/jax: a second run of the same command
    loads its compiled kernels instead of compiling them (entries are keyed by the program and
    the JAX version, so a changed model or JAX compiles anew). Does nothing (returns None) where
    the user chose already: `JAX_COMPILATION_CACHE_DIR` or the `jax_compilation_cache_dir` config,
    or `RAILJAX_COMPILATION_CACHE=off`. Returns the directory it set.
    """
    import os
    from pathlib import Path

    import jax

    if os.environ.get("RAILJAX_COMPILATION_CACHE", "").lower() in ("off", "0", "no", "false"):
        return None
    if os.environ.get("JAX_COMPILATION_CACHE_DIR") or jax.config.jax_compilation_cache_dir:
        return None
    path = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "railjax" / "jax"
    jax.config.update("jax_compilation_cache_dir", str(path))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 1.0)
    return str(path)
