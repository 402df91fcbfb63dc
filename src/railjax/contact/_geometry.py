"""Wheel-rail contact geometry: the contact functions of one wheelset.

Every geometry tier implements `AbstractContactGeometry`: given the wheelset's lateral
displacement relative to the track, u (m, positive to the left), the local gauge G (m, measured
14 mm below the top of rail) and the rail inclination (a slope, 1/40 = 0.025), it returns the
rolling-radius changes, the contact angles, the wheelset roll and rise, the transverse profile
curvatures at the contacts and the lateral positions of the contact points. The equations of
motion see only this interface, so the profile tier (`ProfileGeometry`: S1002 on 60E1) can
replace the conical one; a tier that does not depend on G or the inclination ignores them.

Sign conventions (track frame: x forward, y left, z up; wheel 0 = left, at y = +b):
  * delta_r[j]: rolling radius of wheel j minus the nominal radius r0 (m);
  * gamma[j]: contact angle of wheel j in the wheelset frame, positive as for a coned tread
    whose radius grows towards the flange (rad); the contact normal on the left wheel points
    to the right (lateral component -sin(gamma_l + phi)), on the right wheel to the left
    (+sin(gamma_r - phi)), phi being the wheelset roll;
  * roll: wheelset roll relative to the rail plane, positive left side up (rad);
  * rise: height of the wheelset centre over its height when centred on the nominal gauge (m);
  * wheel_curvature[j], rail_curvature[j]: transverse curvature of the wheel / rail profile at
    contact j (1/m), positive where that body is convex, so their sum is the transverse
    curvature sum of the Hertz problem (`hertz_ellipse(curvature_y=...)`);
  * contact_lateral[j]: lateral distance of contact j from the wheelset centre minus the
    nominal half distance b (m), positive outwards (away from the track centre) on both sides.
"""

from __future__ import annotations

import abc
from typing import NamedTuple

import equinox as eqx
import jax.numpy as jnp
from jaxtyping import Array, Float


class ContactPoints(NamedTuple):
    """Contact functions of a wheelset at one lateral displacement."""

    delta_r: Float[Array, "... 2"]
    """Rolling-radius change of the left and right wheel, m."""
    gamma: Float[Array, "... 2"]
    """Contact angle of the left and right wheel (wheelset frame), rad."""
    roll: Float[Array, "..."]
    """Wheelset roll relative to the rail plane, rad (left side up positive)."""
    rise: Float[Array, "..."]
    """Rise of the wheelset centre over its centred position on the nominal gauge, m."""
    wheel_curvature: Float[Array, "... 2"]
    """Transverse curvature of the left and right wheel profile at the contact, 1/m (convex +)."""
    rail_curvature: Float[Array, "... 2"]
    """Transverse curvature of the left and right rail profile at the contact, 1/m (convex +)."""
    contact_lateral: Float[Array, "... 2"]
    """Lateral offset of each contact point from the nominal +-b, m, positive outwards."""
    kalker_abscissa: Float[Array, "... 2"] | None = None
    """Profile tier: each contact's Hertz axis ratio a/b on Kalker's table axis
    (`railjax.contact.kalker_abscissa`); None where the tier does not tabulate it."""
    hertz_area: Float[Array, "... 2"] | None = None
    """Profile tier: each contact's Hertz area factor, a b / (N / E*)^(2/3), m^(2/3)
    (`railjax.contact.hertz_shape`); None where the tier does not tabulate it."""


class AbstractContactGeometry(eqx.Module):
    """Interface of a wheel-rail geometry tier."""

    @abc.abstractmethod
    def __call__(self, u: Float[Array, "..."], gauge=None, inclination=None) -> ContactPoints:
        """Contact functions at lateral displacement `u` (m) relative to the track, on the local
        gauge `gauge` (m; None: the tier's nominal gauge) and rail inclination (a slope; None:
        the tier's default)."""


class ConicalGeometry(AbstractContactGeometry):
    """Coned wheels on knife-edge rails, linearised (Wickens 1965; Knothe & Stichel 2017, ch. 5).

        delta_r_l = +lambda u,      delta_r_r = -lambda u
        gamma_l   = gamma0 + eps u / b,  gamma_r = gamma0 - eps u / b
        roll      = sigma lambda u / b

    lambda: equivalent conicity (-); gamma0: tread contact angle of the centred wheelset (rad),
    its own parameter: the contact angle of a real tread is a few hundredths of a radian (about
    the 1:40 rail inclination for S1002 on 60E1), far below a typical lambda, and tying it to
    lambda loads each wheel with a spurious centred spin force f23 gamma0 / r0; eps: Wickens'
    contact-angle parameter (-; 0 for a cone on a knife-edge rail, whose wheel-frame contact
    angle is constant); sigma: roll coefficient (-; 1 is the consistent pure-cone value, 0 drops
    the roll effects as in the textbook 2-DOF wheelset); b: half distance between the contact
    points (m).

    The wheelset's vertical position is not a function of u in this tier (no rise). Its
    gravitational stiffness comes only from the lateral components of the normal loads through
    the roll and the contact-angle change: -N_l sin(gamma_l + phi) + N_r sin(gamma_r - phi)
    = -2 Q0 (sigma lambda + eps) u / b to first order, i.e. W (sigma lambda + eps) / b with W the
    axle load (about 27 kN/m for the default coach). The exact geometry of a cone on a
    knife-edge rail, whose centre also rises with u, adds a term of the same order that this
    tier leaves out; both are below 1 % of the primary lateral stiffness per axle (2 x 4 MN/m).
    The profile tier has the rise and the contact-angle change of the real profiles.

    The contact points stay at +-b (contact_lateral = 0). The transverse curvatures are the
    constants `wheel_curvature` / `rail_curvature` (1/m; default 0 for the cone and the knife
    edge, so a caller of Hertz supplies its own), the same on both sides. `gauge` and
    `inclination` are accepted and ignored.
    """

    conicity: Float[Array, ""]
    contact_angle: Float[Array, ""]
    contact_angle_coefficient: Float[Array, ""]
    roll_coefficient: Float[Array, ""]
    half_distance: Float[Array, ""]
    wheel_curvature: Float[Array, ""] = eqx.field(default=0.0, converter=jnp.asarray)
    rail_curvature: Float[Array, ""] = eqx.field(default=0.0, converter=jnp.asarray)

    def __call__(self, u, gauge=None, inclination=None):
        del gauge, inclination  # a cone on knife-edge rails does not depend on them
        u = jnp.asarray(u)
        lam, b = self.conicity, self.half_distance
        dr = lam * u
        dgamma = self.contact_angle_coefficient * u / b
        return ContactPoints(
            delta_r=jnp.stack([dr, -dr], axis=-1),
            gamma=jnp.stack([self.contact_angle + dgamma, self.contact_angle - dgamma], axis=-1),
            roll=self.roll_coefficient * lam * u / b,
            rise=jnp.zeros_like(dr),
            wheel_curvature=jnp.broadcast_to(self.wheel_curvature, dr.shape + (2,)),
            rail_curvature=jnp.broadcast_to(self.rail_curvature, dr.shape + (2,)),
            contact_lateral=jnp.zeros(dr.shape + (2,), dr.dtype),
        )

    @classmethod
    def from_vehicle(cls, vehicle) -> "ConicalGeometry":
        """The conical tier with the vehicle's conicity, coefficients and contact distance."""
        return cls(
            conicity=vehicle.conicity,
            contact_angle=vehicle.contact_angle,
            contact_angle_coefficient=vehicle.contact_angle_coefficient,
            roll_coefficient=vehicle.roll_coefficient,
            half_distance=vehicle.contact_half_distance,
        )
