"""Contact tiers behind one interface: each returns the forces of the rails on the wheels.

The equations of motion (`VehicleDynamics.evaluate`) do not know which tier they run on. A
contact model answers three questions about the wheelsets over the track point `tp`:

  * `wheelset_pose(dyn, t, tp, pose, rate, u, ud)`: the poses the contact constrains. The rigid
    tiers (conical, profile) fix each wheelset's roll to the contact geometry's (plus the
    rails' cross-level) and hand the geometry on; the multi-point tier leaves the poses as they
    are (its wheelsets' roll is a degree of freedom, `roll_is_dof`).
  * `wheel_forces(dyn, t, tp, pose, rate, wrench, geometry, u, ud, psi_rel, support)`: a `WheelForces`,
    the force of each rail (with its check rail) on its wheel in the track frame, (w, 2, 3),
    and its moment about the wheelset's centre, (w, 2, 3), with the `ContactState` to record.
    The vertical forces carry the static wheel load Q0; `wrench` is the suspension's, which the
    rigid tiers need for their roll balance; `support` the track model's rail under each wheel
    (`railjax.vehicle._track_models.RailSupport`).
  * `two_point_onset(dyn, tp, gauge, inclination)`: the lateral displacement towards each rail
    at which the wheel's second contact begins (the margins of Omega).

The dynamics add the forces and moments to the wheelsets' wrench and keep the components that
are degrees of freedom (`Layout.dof_component`): a rigid tier's roll and pitch moments act on
constraints and drop out; the multi-point tier's roll moment turns its wheelsets.

Tiers (MODEL.md sections 3 and 5; docs/model.md):
  * `ConicalContact`: the vehicle's conicity and contact-angle parameters, a dead-band flange
    spring, wheel loads from two rail springs split by the roll balance;
  * `ProfileContact`: the rigid contact functions of real profiles at the local gauge
    (`railjax.contact.ProfileGeometry`), the profiles' own flange contact, the same rail springs;
  * `MultipointContact`: each wheel's tread and flange patches
    (`railjax.contact.wheelset_patch_contact`), each with its Hertz approach in series with the
    rail support; the wheelsets roll on them.
"""

from __future__ import annotations

from typing import ClassVar, NamedTuple

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from ..contact import (
    ConicalGeometry,
    CreepCoefficients,
    ProfileGeometry,
    at_load,
    creep_coefficients,
    flange_force,
    flange_margin,
    linear_creep_forces,
    saturate,
    wheelset_creepages,
)
from ..contact._hertz import reduced_modulus
from ..contact._patches import PatchTable, wheelset_patch_contact
from ._layout import ROLL, YAW, Z

_SIDE = np.array([1.0, -1.0])  # numpy: importing railjax must not start the JAX backend


class ContactState(NamedTuple):
    """Per-wheelset contact quantities at one instant (leading axis: wheelsets)."""

    x: Float[Array, "w"]  # m, wheelset position along the track
    u: Float[Array, "w"]  # m, lateral displacement relative to the track centre line
    clearance: Float[Array, "w 2"]  # m, flangeway clearance to the left/right gauge face
    margin: Float[Array, "w"]  # m, distance to flange contact (>= 0: one-point contact)
    normal_load: Float[Array, "w 2"]  # N
    creep_lateral: Float[Array, "w 2"]  # N
    creep_longitudinal: Float[Array, "w 2"]  # N
    flange: Float[Array, "w 2"]  # N, lateral flange force on the wheelset (left/right flange)
    lateral_force: Float[Array, "w"]  # N, total lateral contact force on the wheelset
    wheel_lateral: Float[Array, "w 2"]  # N, lateral force of rail j on wheel j (track frame, y left)
    rail_deflection: Float[Array, "w 2"]  # m, down positive: the rail's deflection under wheel j


class WheelForces(NamedTuple):
    """What a contact tier returns: the forces of the rails on the wheels (module docstring)."""

    force: Float[Array, "w 2 3"]  # N, of rail j (and its check rail) on wheel j, track frame (x, y, z up)
    moment: Float[Array, "w 2 3"]  # N m, about the wheelset's centre, track frame
    state: ContactState


def _check_rail_springs(dyn, u, ud, clearance):
    """Check rails (and the conical tier's flanges): dead-band springs at the given clearances
    (w, 2), `railjax.contact.flange_force`; (w, 2) lateral forces on the wheelset, N."""
    v = dyn.vehicle
    fl = flange_force(u, ud, clearance[:, 0], clearance[:, 1], v.flange_stiffness, v.flange_damping,
                      v.flange_smoothing, smooth=(dyn.flange == "smooth"))
    return jnp.stack([fl.left, fl.right], axis=-1)


class _Limits(eqx.Module):
    """Omega's side limits of a tier whose two-point onset depends on the gauge (and the rail
    inclination) only: the onset and the Track's check-rail play."""

    def side_limits(self, dyn, tp, x, gauge=None, track_check=None, inclination=None):
        """(two-point onset, check-rail play), each (w, 2) m, at the wheelsets' track positions x
        (m, (w,); unused here): the limits of Omega's four side margins
        (`VehicleDynamics.side_margins`: onset_l - u, c_l - u, onset_r + u, c_r + u), at the
        given gauge, check-rail play and inclination (None: the track's at tp)."""
        check = tp.check_clearance if track_check is None else track_check
        return self.two_point_onset(dyn, tp, gauge, inclination), check


class _RigidContact(_Limits):
    """One rigid contact point per wheel (the conical and profile tiers): the wheelset's roll
    and rise follow the contact geometry, its wheel loads two rail springs (`rail_spring_loads`)."""

    roll_is_dof: ClassVar[bool] = False

    def _geometry(self, dyn, t, tp, u, ud):
        """(contact points, (roll rate, rise rate)) of the tier at u (m), u' (m/s)."""
        raise NotImplementedError

    def _creep_reference(self, dyn, contact) -> CreepCoefficients:
        return dyn.creep_reference

    def wheelset_pose(self, dyn, t, tp, pose, rate, u, ud):
        ws = dyn.layout.wheelsets
        V = dyn.speed_at(t)
        contact, (roll_rate, rise_rate) = self._geometry(dyn, t, tp, u, ud)
        pose = pose.at[ws, ROLL].set(contact.roll + tp.cross_level)
        rate = rate.at[ws, ROLL].set(roll_rate + V * tp.cross_level_rate)  # total wheelset roll rate
        return pose, rate, (contact, rise_rate)

    def _spring_clearance(self, dyn, tp):
        return tp.check_clearance

    def wheel_forces(self, dyn, t, tp, pose, rate, wrench, geometry, u, ud, psi_rel, support) -> WheelForces:
        v, trk = dyn.vehicle, dyn.track
        ws = dyn.layout.wheelsets
        V = dyn.speed_at(t)
        b, r0, q0 = v.contact_half_distance, v.wheel_radius, v.static_wheel_load
        contact, rise_rate = geometry
        z_ws, zd_ws, psid_ws = pose[ws, Z], rate[ws, Z], rate[ws, YAW]
        roll_total, roll_rate = pose[ws, ROLL], rate[ws, ROLL]

        onset = self.two_point_onset(dyn, tp)
        clearance = jnp.minimum(onset, tp.check_clearance)
        flange = _check_rail_springs(dyn, u, ud, self._spring_clearance(dyn, tp))

        # normal loads: the two rail springs under the wheelset, split by its roll balance
        roll_moment = wrench[ws, ROLL] + r0 * flange.sum(-1)
        raw = rail_spring_loads(
            q0 / trk.reference_stiffness, tp.vertical + contact.rise - z_ws, V * tp.vertical_rate + rise_rate - zd_ws,
            tp.stiffness, trk.damping, roll_moment, b,
        )
        width = 0.01 * q0
        normal = width * jax.nn.softplus(raw / width)

        # creep forces. Slip = wheel material velocity - rail velocity (the rail does not move):
        # the lateral creepage takes the yaw relative to the track, the longitudinal and spin
        # creepages the absolute yaw rate (on a curve of radius R the rail-length term b / R;
        # Knothe & Stichel 2017, sec. 5.2; Wickens 2003, ch. 3); the spin of the contact's normal
        # is sin(gamma) / r0. The wheelset is unbraked and its spin is not a degree of freedom: it
        # spins at the mean of its two rolling radii (no net longitudinal creep of a centred
        # wheelset; 0 for cones)
        gamma = contact.gamma
        tilt = gamma + _SIDE * roll_total[:, None]  # contact angle in the track frame
        delta_r = contact.delta_r - contact.delta_r.mean(axis=-1, keepdims=True)
        creep = wheelset_creepages(V, r0, b, delta_r, jnp.sin(gamma), ud, roll_rate, psi_rel, psid_ws)
        # the vertical track force N balances the normal force's vertical component: N / cos
        contact_normal = normal / jnp.cos(tilt)
        ratio = jnp.maximum(contact_normal / q0, 1e-9)
        reference = self._creep_reference(dyn, contact)
        # Hertz-Kalker coefficients follow the load (`at_load`); fixed ones stay fixed
        coeff = CreepCoefficients(*(
            f_ref if getattr(v, name) is not None else f_load
            for f_ref, f_load, name in zip(reference, at_load(reference, ratio), ("f11", "f22", "f23", "f33"))
        ))
        forces = linear_creep_forces(creep, coeff)
        if dyn.creep_law == "vermeulen_johnson":
            forces = saturate(forces, contact_normal, v.friction_coefficient)

        # lateral components of the contact normals, N tan(gamma_j +- phi): -left, +right
        normal_lateral = -_SIDE * normal * jnp.tan(tilt)
        wheel_lateral = forces.lateral + normal_lateral + flange
        # the moment about the wheelset centre of forces at (0, s_j b, -r0); only its yaw acts
        # (roll and pitch are constraints of a rigid tier): -s_j b F_x + the spin moment
        zero = jnp.zeros_like(normal)
        force = jnp.stack([forces.longitudinal, wheel_lateral, normal], axis=-1)
        moment = jnp.stack([_SIDE * b * normal + r0 * wheel_lateral, zero,
                            -_SIDE * b * forces.longitudinal + forces.spin_moment], axis=-1)
        state = ContactState(
            x=tp_x(dyn, t), u=u, clearance=clearance, margin=flange_margin(u, clearance[:, 0], clearance[:, 1]),
            normal_load=normal, creep_lateral=forces.lateral, creep_longitudinal=forces.longitudinal, flange=flange,
            lateral_force=wheel_lateral.sum(-1), wheel_lateral=wheel_lateral,
            rail_deflection=normal / tp.stiffness,  # the rail spring's quasi-static share
        )
        return WheelForces(force, moment, state)


def tp_x(dyn, t):
    """Each wheelset's position along the track at time t, m."""
    return dyn.position_at(t) + dyn.body_x_offsets()[dyn.layout.wheelsets]


class ConicalContact(_RigidContact):
    """The conical tier: the vehicle's equivalent conicity and contact-angle parameters
    (`railjax.contact.ConicalGeometry`), its flanges dead-band springs at the flangeway
    clearance (G - S_w) / 2 (or the check rail's, where closer)."""

    name: ClassVar[str] = "conical"
    profile: ClassVar[None] = None
    patches: ClassVar[None] = None

    def _geometry(self, dyn, t, tp, u, ud):
        contact, contact_rate = jax.jvp(ConicalGeometry.from_vehicle(dyn.vehicle), (u,), (ud,))
        return contact, (contact_rate.roll, contact_rate.rise)

    def inclination(self, tp):
        return None

    def two_point_onset(self, dyn, tp, gauge=None, inclination=None):
        gauge = tp.gauge if gauge is None else gauge
        gap = 0.5 * (gauge - dyn.vehicle.flange_face_distance)
        return jnp.stack([gap, gap], axis=-1)

    def _spring_clearance(self, dyn, tp):
        return jnp.minimum(self.two_point_onset(dyn, tp), tp.check_clearance)


class _ProfileOnset(_Limits):
    """The two-point onset of real profiles at the local gauge (profile and multi-point tiers)."""

    profile: ProfileGeometry

    def inclination(self, tp):
        """The rail inclination the profile tables are read at: the track's where the table
        holds several (`resolve_profile` checked they cover it), else the table's own (None)."""
        return tp.inclination if self.profile.varies_with_inclination and tp.inclination is not None else None

    def two_point_onset(self, dyn, tp, gauge=None, inclination=None):
        gauge = tp.gauge if gauge is None else gauge
        return self.profile.two_point_offset(gauge, self.inclination(tp) if inclination is None else inclination)


class ProfileContact(_ProfileOnset, _RigidContact):
    """The profile tier: the rigid contact functions of real profiles at the local gauge
    (`railjax.contact.ProfileGeometry`, default S1002 on 60E1 at 1:40), whose flange contact is
    the profiles' own; Hertz-Kalker creep coefficients at each contact's tabulated Hertz shape."""

    name: ClassVar[str] = "profile"
    patches: ClassVar[None] = None

    def _geometry(self, dyn, t, tp, u, ud):
        V = dyn.speed_at(t)
        return self.profile.running_with_rates(u, tp.gauge, self.inclination(tp), ud, V * tp.gauge_slope)

    def _creep_reference(self, dyn, contact) -> CreepCoefficients:
        v = dyn.vehicle
        per_contact = creep_coefficients(v.static_wheel_load, contact.kalker_abscissa, contact.hertz_area,
                                         v.youngs_modulus, v.poisson_ratio)
        return CreepCoefficients(*(
            f_hk if getattr(v, name) is None else f_fixed
            for f_hk, f_fixed, name in zip(per_contact, dyn.creep_reference, ("f11", "f22", "f23", "f33"))
        ))


class MultipointContact(_ProfileOnset):
    """The multi-point tier: each wheel's candidate patches (`railjax.contact.PatchTable`,
    tread and flange), each with its own Hertz approach in series with the rail support
    (`railjax.contact.wheelset_patch_contact`); the wheelsets' roll is a degree of freedom, so
    the lateral forces transfer load. The profile table gives the two-point onset of Omega's
    margins; the check rails stay dead-band springs on the flange backs (guidance)."""

    patches: PatchTable
    name: ClassVar[str] = "multipoint"
    roll_is_dof: ClassVar[bool] = True

    def reference_height(self, dyn) -> Float[Array, "..."]:
        """The axle centre's height above the undeflected rails (the patch table's datum) at the
        static equilibrium on the approach: the centred wheelset's tread patch carries Q0 (its
        normal force Q0 / cos(theta0), Hertz's approach) on a rail deflected statically by the
        track model's `static_deflection` (Q0 / k_ref for the Winkler spring), m."""
        v, tab = dyn.vehicle, self.patches
        h0, theta0, kappa0 = tab.centre
        e_star = reduced_modulus(v.youngs_modulus, v.poisson_ratio)
        q0 = v.static_wheel_load
        approach = kappa0 * jnp.cbrt(q0 / jnp.cos(theta0) / e_star) ** 2
        return h0 - approach / jnp.cos(theta0) - dyn.track_model.static_deflection(dyn)

    def wheelset_pose(self, dyn, t, tp, pose, rate, u, ud):
        return pose, rate, None

    def wheel_forces(self, dyn, t, tp, pose, rate, wrench, geometry, u, ud, psi_rel, support) -> WheelForces:
        v = dyn.vehicle
        ws = dyn.layout.wheelsets
        V = dyn.speed_at(t)
        side = jnp.asarray(_SIDE)
        tab = self.patches
        roll, roll_rate = pose[ws, ROLL], rate[ws, ROLL]
        z_ws, zd_ws, psid_ws = pose[ws, Z], rate[ws, Z], rate[ws, YAW]
        # each wheel relative to its own rail: a gauge deviation moves each rail by half of it
        d = side * u[:, None] - 0.5 * (tp.gauge - tab.nominal_gauge)[:, None]
        d_rate = side * ud[:, None] - 0.5 * (V * tp.gauge_slope)[:, None]
        phi = side * (roll - tp.cross_level)[:, None]
        phi_rate = side * (roll_rate - V * tp.cross_level_rate)[:, None]
        # the axle centre above the rail's top: the track's geometry lowered by the track model's
        # deflection (zero for the Winkler spring, whose deflection is solved with the patches)
        datum = jnp.broadcast_to(self.reference_height(dyn), d.shape)  # one, or per wheel (a track with mass)
        height = datum + (z_ws - tp.vertical)[:, None] + support.deflection
        height_rate = (zd_ws - V * tp.vertical_rate)[:, None] + support.deflection_rate
        contact = wheelset_patch_contact(
            tab, d, phi, height, d_rate=d_rate, phi_rate=phi_rate, height_rate=height_rate, speed=V,
            lateral_velocity=ud, vertical_velocity=height_rate, roll_rate=roll_rate, yaw=psi_rel, yaw_rate=psid_ws,
            stiffness=support.stiffness, damping=support.damping, youngs_modulus=v.youngs_modulus,
            poisson_ratio=v.poisson_ratio, friction=v.friction_coefficient, creep_law=dyn.creep_law,
        )
        # check rails on the flange backs: springs at the check clearances (guidance, not a
        # patch), acting at the wheel's height below the axle: roll moment r0 F_y
        flange = _check_rail_springs(dyn, u, ud, tp.check_clearance)
        zero = jnp.zeros_like(flange)
        force = contact.force + jnp.stack([zero, flange, zero], axis=-1)
        moment = contact.moment + jnp.stack([v.wheel_radius * flange, zero, zero], axis=-1)
        clearance = jnp.minimum(self.two_point_onset(dyn, tp), tp.check_clearance)
        state = ContactState(
            x=tp_x(dyn, t), u=u, clearance=clearance, margin=flange_margin(u, clearance[:, 0], clearance[:, 1]),
            normal_load=contact.force[..., 2],
            creep_lateral=jnp.sum(contact.creep_lateral * jnp.cos(contact.patches.angle), axis=-1),
            creep_longitudinal=contact.force[..., 0], flange=flange, lateral_force=force[..., 1].sum(-1),
            wheel_lateral=force[..., 1], rail_deflection=support.deflection + contact.rail_deflection,
        )
        return WheelForces(force, moment, state)


def rail_spring_loads(deflection0, rail_rise, rail_rise_rate, stiffness, damping, roll_moment, half_distance):
    """Wheel loads from the two rail springs under a wheelset, split by its roll balance, N.

    The track under wheel j is a spring k_j (and damper c) compressed by
    D_j = d0_j + z_rail,j - z (d0_j = Q0 / k_j at the start of the track, so the loads are Q0 at
    rest there). The wheelset is free to roll on its two rail springs (they are some hundred
    times stiffer than the primary suspension, so this roll settles quasi-statically): it takes
    the extra roll phi' for which the load difference balances the roll moment M_x of the
    suspension and flange forces, N_l - N_r = -M_x / b, with N_j = k_j (D_j - s_j b phi') + c D_j'.
    Hence
        b phi' = (k_l D_l - k_r D_r + c (D_l' - D_r') + M_x / b) / (k_l + k_r)
        N_j    = (N_l + N_r) / 2 - s_j M_x / (2 b),
        N_l + N_r = k_l D_l + k_r D_r + c (D_l' + D_r') - (k_l - k_r) b phi',
    so uneven support (k_l != k_r) changes the deflection, not the split of the static load:
    4 k_l k_r / (k_l + k_r) is the axle's vertical stiffness and N_l = N_r = Q0 at rest. The roll
    phi' (of order 1e-4 rad) is left out of the wheelset's kinematics.

    **Arguments:** deflection0 (2,) m; rail_rise z_rail - z (w,) m, the same for both wheels
    (the cross-level is taken up by the wheelset's kinematic roll), and its rate (w,) m/s;
    stiffness (w, 2) N/m; damping N s/m; roll_moment (w,) N m; half_distance b, m.
    **Returns:** (w, 2) wheel loads before the lift-off clamp, N.
    """
    d = deflection0 + rail_rise[..., None]
    rate = jnp.broadcast_to(rail_rise_rate[..., None], stiffness.shape)
    k_l, k_r = stiffness[..., 0], stiffness[..., 1]
    b_phi = (k_l * d[..., 0] - k_r * d[..., 1] + damping * (rate[..., 0] - rate[..., 1]) + roll_moment / half_distance) / (k_l + k_r)
    total = (stiffness * d).sum(-1) + damping * rate.sum(-1) - (k_l - k_r) * b_phi
    return 0.5 * total[..., None] - _SIDE * (roll_moment / (2.0 * half_distance))[..., None]


CONTACT_MODELS = {"conical": ConicalContact, "profile": ProfileContact, "multipoint": MultipointContact}
"""The contact tiers by name (`VehicleDynamics.build(contact=...)`)."""
