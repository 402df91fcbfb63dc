"""Shared test setup: float64 (railjax enables it on import), JAX's persistent compilation
cache, and session-wide vehicles and tracks so compiled functions are reused across tests.

The cache lives in the user's cache directory (~/.cache/railjax/jax-tests, or
$RAILJAX_TEST_CACHE), not in the clone, so that a fresh clone on the same machine (CI) reuses
what an earlier run compiled: entries are keyed by the compiled program and the JAX version,
so a changed model compiles anew. The cold and warm timings of the suite are in the README."""

import os
from pathlib import Path

import jax
import pytest

import railjax

_USER_CACHE = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "railjax" / "jax-tests"
_CACHE = Path(os.environ.get("RAILJAX_TEST_CACHE") or _USER_CACHE)
jax.config.update("jax_compilation_cache_dir", str(_CACHE))
jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.5)
jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)
# the CLI and worker subprocesses the tests start use the same cache (the CLI keeps to a
# JAX_COMPILATION_CACHE_DIR it is given, railjax._cacheable.use_persistent_cache)
os.environ.setdefault("JAX_COMPILATION_CACHE_DIR", str(_CACHE))


@pytest.fixture(scope="session")
def coach():
    return railjax.Vehicle.default("coach")


@pytest.fixture(scope="session")
def turnout():
    return railjax.Turnout.default()


@pytest.fixture(scope="session")
def straight():
    return railjax.Track.straight(200.0)


def textbook_wheelset(**overrides):
    """The `wheelset` layout reduced to the textbook 2-DOF model's assumptions:
    fixed creep coefficients f11 = f22 = 1e7 N, no spin creep (f23 = f33 = 0), no roll and no
    contact-angle effects, no primary damping."""
    v = railjax.Vehicle.default("wheelset")
    settings = dict(
        f11=1.0e7, f22=1.0e7, f23=0.0, f33=0.0, roll_coefficient=0.0, contact_angle_coefficient=0.0,
        primary_cx=0.0, primary_cy=0.0, primary_cz=0.0,
    )
    settings.update(overrides)
    for name, value in settings.items():
        v = v.set(name, value)
    return v
