"""Random gauge realisations G(x, omega) = G0(x) + dG(x, omega) (MODEL.md section 5).

Two generators behind one interface (`AbstractGaugeGenerator.deviation(key, x)`):

* `IndependentNormalGauge` — the paper's: independent normal deviations at nodes spaced
  `spacing` (m; default the 0.6 m sleeper spacing) over the turnout, C1 cubic between nodes
  (K&KA 2021 treat the gauge at each point of the turnout as a normal random variable fitted to
  the gauge histogram, Figures 5-7).
* `CorrelatedGauge` — a stationary Gaussian field with a given one-sided spectral density,
  sampled exactly by a random Fourier series dG(x) = sum_k a_k cos(W_k x) + b_k sin(W_k x),
  a_k, b_k ~ N(0, S(W_k) dW) (Shinozuka & Deodatis 1991, with Gaussian amplitudes): from a std
  and correlation length (exponential covariance), or from the ORE B176 gauge spectrum.

Realisation k always uses `jax.random.fold_in(key, k)`, so it is the same whatever the batch
size, chunking or device count. Deviations are tapered to zero over `taper` m at both ends of
the region so the vehicle enters and leaves in steady state.
"""

from __future__ import annotations

import abc
import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from .._errors import check_scalar
from ._interp import hermite_uniform


def _taper(x, start, end, length):
    """1 inside [start + length, end - length], cosine to 0 at start and end, 0 outside."""
    up = 0.5 * (1 - jnp.cos(jnp.pi * jnp.clip((x - start) / length, 0.0, 1.0)))
    down = 0.5 * (1 - jnp.cos(jnp.pi * jnp.clip((end - x) / length, 0.0, 1.0)))
    return up * down


class AbstractGaugeGenerator(eqx.Module):
    """Interface: `deviation(key, x)` -> gauge deviation dG (m) at positions x (m)."""

    region: tuple[float, float] = eqx.field(static=True, default=(0.0, 70.0))
    taper: float = eqx.field(static=True, default=2.0)

    @abc.abstractmethod
    def deviation(self, key, x) -> Float[Array, "n"]:
        """Gauge deviation (m) of the realisation drawn with `key`, at positions x (m)."""

    def realisation(self, track, key, index):
        """The track with the gauge of realisation `index` (uses fold_in(key, index))."""
        k = jax.random.fold_in(key, index)
        x = jnp.asarray(track.x)
        return track.with_gauge(track.gauge + self.deviation(k, x))

    def __check_init__(self):
        a, b = self.region
        if not (math.isfinite(a) and math.isfinite(b) and b > a):
            raise ValueError(f"region = {self.region!r} m is not allowed; it must be (start, end) with end > start.")
        if not (math.isfinite(self.taper) and 0 < self.taper <= 0.5 * (b - a)):
            raise ValueError(f"taper = {self.taper!r} m is not allowed; it must be > 0 and <= half the region.")


CALIBRATED_GAUGE_STD = 2.19e-3
"""Default std of the paper's gauge deviation, m: the one turnout quantity calibrated (MODEL.md
section 4), so that the default coach's trajectory STS probability at 200 km/h over the default
turnout (conical tier) equals the 0.85 that K&KA 2021 report at 200 km/h
(experiments/kisilowski2021/calibrate.py: 2.192 mm, n = 512, seed 1; 2.342 mm before the
physics corrections of issue 10). The paper's 0.85 comes from its pointwise estimator, so this
sets one estimator of ours to the other's published value: a calibration, not a comparison."""

CALIBRATED_GAUGE_STD_PROFILE = 1.497e-3
"""The same calibration on the profile contact tier (S1002 / 60E1 1:40, where each realisation's
gauge changes the contact geometry): P_STS(200 km/h) = 0.85 for the default coach over the
default turnout, at the paper's 4096 realisations (`python experiments/kisilowski2021/calibrate.py
--contact profile --n 4096 --lo-mm 1.3 --hi-mm 1.9 --iterations 5`: 1.497 mm, bracket
1.4875-1.506 mm, seed 1; experiments/profile_tier/results/calibration_n4096.json). The earlier
256-realisation calibration gave 1.445 mm (bracket 1.422-1.469 mm, results/calibration.json),
where 4096 realisations then read 0.878: the smaller sample's error. The default of `railjax
sts`, whose default tier is the profile tier."""


class IndependentNormalGauge(AbstractGaugeGenerator):
    """The paper's generator: i.i.d. N(0, std^2) deviations at nodes `spacing` m apart.

    **Arguments:** std (m; default `CALIBRATED_GAUGE_STD`), spacing (m, static; default the
    0.6 m sleeper spacing), region (m; default the turnout, 0-70 m), taper (m), draw_float32
    (static; default False): draw the normal deviates in float32 whatever JAX's precision, so
    that a float64 and a float32 run (`railjax sts --precision float32`) integrate the same
    tracks (`jax.random.normal` draws other numbers in float32 than in float64; by default each
    precision draws its own, a different sample of the same distribution).
    """

    std: Float[Array, ""] = eqx.field(converter=lambda v: jnp.asarray(v, dtype=float), default=CALIBRATED_GAUGE_STD)
    spacing: float = eqx.field(static=True, default=0.6)
    draw_float32: bool = eqx.field(static=True, default=False)

    def __check_init__(self):
        check_scalar("std", self.std, "nonnegative")
        if not (math.isfinite(self.spacing) and self.spacing > 0):
            raise ValueError(f"spacing = {self.spacing!r} m is not allowed; it must be > 0.")
        if not isinstance(self.draw_float32, bool):
            raise ValueError(f"draw_float32 = {self.draw_float32!r} is not allowed; it must be True or False.")

    def deviation(self, key, x):
        start, end = self.region
        n_nodes = int(math.floor((end - start) / self.spacing)) + 1
        draw = jax.random.normal(key, (n_nodes,), dtype=jnp.float32 if self.draw_float32 else float)
        values = self.std * draw.astype(self.std.dtype)
        dg, _, _ = hermite_uniform(values, start, self.spacing, x)  # C1 between the nodes
        return dg * _taper(x, start, end, self.taper)


# ORE B176 / ERRI "German" spectra (REFERENCES.md): Omega in rad/m
ORE_B176 = {
    "omega_c": 0.8246,
    "omega_r": 0.0206,
    "omega_s": 0.4380,
    "alignment_A": {"low": 2.119e-7, "high": 6.125e-7},  # m rad
}


def ore_b176_gauge_psd(omega, level: str = "low"):
    """One-sided gauge PSD of the ORE B176 spectra, m^2/(rad/m):
    S(W) = A W_c^2 W^2 / ((W^2 + W_r^2)(W^2 + W_c^2)(W^2 + W_s^2)), A the alignment constant."""
    p = ORE_B176
    A = p["alignment_A"][level]
    w2 = jnp.asarray(omega) ** 2
    return A * p["omega_c"] ** 2 * w2 / ((w2 + p["omega_r"] ** 2) * (w2 + p["omega_c"] ** 2) * (w2 + p["omega_s"] ** 2))


class CorrelatedGauge(AbstractGaugeGenerator):
    """Stationary Gaussian gauge deviation with a given spectrum (random Fourier series).

    Build with `CorrelatedGauge.exponential(std, correlation_length)` (covariance
    std^2 exp(-|r|/l), one-sided PSD S(W) = 2 std^2 l / (pi (1 + (W l)^2))) or
    `CorrelatedGauge.ore_b176(level)`. `omegas` (rad/m) and `psd` (m^2/(rad/m)) are the
    discretised one-sided spectrum on an evenly spaced band.
    """

    omegas: Float[Array, "k"] = eqx.field(default=None)
    psd: Float[Array, "k"] = eqx.field(default=None)

    @property
    def std(self):
        """Standard deviation of the discretised field (before tapering), m."""
        d = self.omegas[1] - self.omegas[0]
        return jnp.sqrt(jnp.sum(self.psd) * d)

    def deviation(self, key, x):
        d = self.omegas[1] - self.omegas[0]
        ka, kb = jax.random.split(key)
        sigma = jnp.sqrt(self.psd * d)
        a = sigma * jax.random.normal(ka, self.omegas.shape)
        b = sigma * jax.random.normal(kb, self.omegas.shape)
        phase = jnp.asarray(x)[:, None] * self.omegas[None, :]
        dg = jnp.cos(phase) @ a + jnp.sin(phase) @ b
        start, end = self.region
        return dg * _taper(jnp.asarray(x), start, end, self.taper)

    @classmethod
    def exponential(cls, std: float, correlation_length: float, *, wavelengths=(1.0, 200.0), n_terms=512, region=(0.0, 70.0), taper=2.0):
        """Exponential covariance std^2 exp(-|r| / l) on the wavelength band (m)."""
        check_scalar("std", std, "nonnegative")
        check_scalar("correlation_length", correlation_length, "positive")
        w = _band(wavelengths, n_terms)
        l = correlation_length
        psd = 2.0 * std**2 * l / (np.pi * (1.0 + (w * l) ** 2))
        # rescale so the discretised band carries the whole variance std^2
        psd = psd * std**2 / max(np.sum(psd) * (w[1] - w[0]), 1e-300) if std > 0 else psd
        return cls(region=region, taper=taper, omegas=jnp.asarray(w), psd=jnp.asarray(psd))

    @classmethod
    def ore_b176(cls, level: str = "low", *, wavelengths=(1.0, 100.0), n_terms=512, region=(0.0, 70.0), taper=2.0):
        """The ORE B176 gauge spectrum ('low' or 'high' disturbance) on the wavelength band (m)."""
        if level not in ("low", "high"):
            raise ValueError(f"level = {level!r} is not allowed; choose 'low' or 'high'.")
        w = _band(wavelengths, n_terms)
        return cls(region=region, taper=taper, omegas=jnp.asarray(w), psd=ore_b176_gauge_psd(jnp.asarray(w), level))


def _band(wavelengths, n_terms):
    lo, hi = wavelengths
    if not (0 < lo < hi):
        raise ValueError(f"wavelengths = {wavelengths!r} m is not allowed; need 0 < shortest < longest.")
    w_min, w_max = 2 * np.pi / hi, 2 * np.pi / lo
    dw = (w_max - w_min) / n_terms
    return w_min + dw * (np.arange(n_terms) + 0.5)
