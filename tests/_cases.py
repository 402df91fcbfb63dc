"""Small, cheap Monte Carlo cases shared by the tests and their subprocess workers."""

import equinox as eqx
import jax.numpy as jnp
import numpy as np

import railjax
from railjax.track import IndependentNormalGauge

SPEED = 30.0
REGION = (10.0, 50.0)


def small_case(draw_float32: bool = False):
    """A cheap stand-in for the coach over the turnout: one wheelset with the coach's primary
    suspension over 60 m of narrow-gauge track (2 mm flangeway clearance) with a 1 mm lateral
    alignment wave, gauge deviations of 1.5 mm std on 10-50 m; margins come close to zero, so
    both outcomes occur."""
    vehicle = railjax.Vehicle.default("wheelset")
    track = railjax.Track.straight(60.0, dx=0.1, gauge=1.429)
    x = track.x
    window = np.clip((x - 5.0) / 5.0, 0, 1) * np.clip((55.0 - x) / 5.0, 0, 1)
    track = eqx.tree_at(lambda t: t.alignment, track, jnp.asarray(1e-3 * np.sin(2 * np.pi * x / 20.0) * window))
    generator = IndependentNormalGauge(std=1.5e-3, spacing=0.6, region=REGION, draw_float32=draw_float32)
    return vehicle, track, generator
