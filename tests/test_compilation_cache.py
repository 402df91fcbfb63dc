"""Compiled programs can go into JAX's persistent compilation cache (railjax._cacheable).

JAX 0.10 does not write a program with a host callback to the persistent cache, and diffrax's
argument checks compile to host callbacks whenever the duration or the saved instants are traced.
Without these tests passing, every process compiles every crossing kernel anew (a minute each)."""

import os
import subprocess
import sys

import diffrax
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import railjax
from railjax.simulate import SolverOptions, _simulate, initial_state
from railjax.vehicle import VehicleDynamics


def _has_host_callback(lowered) -> bool:
    return "callback" in lowered.as_text()


def test_a_plain_diffrax_solve_with_traced_save_instants_has_a_host_callback():
    # the control: this is what the tests below guard against (if a diffrax release stops
    # compiling its checks to callbacks, this fails and railjax._cacheable can go)
    def run(duration):
        return diffrax.diffeqsolve(diffrax.ODETerm(lambda t, y, a: -y), diffrax.Tsit5(), 0.0, duration, 0.01, jnp.ones(2),
                                   saveat=diffrax.SaveAt(ts=jnp.linspace(0.0, 1.0, 5) * duration),
                                   stepsize_controller=diffrax.PIDController(rtol=1e-6, atol=1e-9), throw=False).ys

    assert _has_host_callback(jax.jit(run).lower(1.0))


def test_a_railjax_solve_with_traced_duration_has_no_host_callback(straight):
    v = railjax.Vehicle.default("wheelset")
    dynamics = VehicleDynamics.build(v, straight, jnp.asarray(30.0))
    lowered = _simulate.lower(dynamics, initial_state(dynamics, 1e-3), jnp.asarray(0.5), 11, SolverOptions(), diffrax.RecursiveCheckpointAdjoint())
    assert not _has_host_callback(lowered)
    # and the checks it defers still run with their own values: the same solve gives what
    # simulate gives
    traj = railjax.simulate(v, straight, 30.0, duration=0.5, initial_lateral=1e-3, n_save=11)
    assert np.all(np.isfinite(np.asarray(traj.state))) and int(traj.status) == 0


@pytest.mark.parametrize("field, value", [("dt0", 0.0), ("rtol", -1e-6), ("dtmax", float("nan")), ("fixed_step", 0.0),
                                          ("max_steps", 0), ("pcoeff", -0.1), ("icoeff", float("inf")),
                                          ("dtmin", 1.0)])
def test_impossible_solver_options_are_refused_before_tracing(straight, field, value):
    # with diffrax's checks deferred as NaN, railjax checks the options itself
    options = SolverOptions()._replace(**{field: value})
    with pytest.raises(ValueError, match=rf"options\.{field} = .* is not allowed"):
        railjax.simulate(railjax.Vehicle.default("wheelset"), straight, 30.0, duration=0.5, options=options)


def _cache_dir_in_subprocess(env_extra):
    env = {k: v for k, v in os.environ.items() if k not in ("JAX_COMPILATION_CACHE_DIR", "RAILJAX_COMPILATION_CACHE")}
    env.update(env_extra)
    code = ("import jax, railjax._cacheable as c; d = c.use_persistent_cache(); "
            "print(d, jax.config.jax_compilation_cache_dir)")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120, check=True)
    return out.stdout.split()


def test_the_cli_cache_directory_and_the_users_choice(tmp_path):
    # default: under XDG_CACHE_HOME; the user's JAX_COMPILATION_CACHE_DIR or "off" wins
    set_dir, config = _cache_dir_in_subprocess({"XDG_CACHE_HOME": str(tmp_path)})
    assert set_dir == config == str(tmp_path / "railjax" / "jax")
    set_dir, config = _cache_dir_in_subprocess({"JAX_COMPILATION_CACHE_DIR": str(tmp_path / "mine")})
    assert set_dir == "None" and config == str(tmp_path / "mine")
    set_dir, config = _cache_dir_in_subprocess({"RAILJAX_COMPILATION_CACHE": "off", "XDG_CACHE_HOME": str(tmp_path)})
    assert set_dir == "None" and config == "None"
