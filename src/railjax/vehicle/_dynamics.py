"""Equations of motion of a rail vehicle on track: one pure `eqx.Module` for every layout.

The state is y = (q, q_dot), q the generalised coordinates of `Layout.dof_names` (SI units,
measured from the static equilibrium on the approach track). For every body the
Newton-Euler equations are linearised in small rotations with a diagonal mass matrix:

    M q_ddot = Q_susp(q, q_dot) + Q_contact(q, q_dot, t)

Q_susp: every primary and secondary element is a linear spring-damper between attachment
points r_a, r_b of two bodies (displacement of a point: u + theta x r); its force
F = K (d_b - d_a) + C (d_b_dot - d_a_dot) and moment r x F act on both bodies.
Q_contact (wheelsets only): the forces of the rails on the wheels, F_j (track frame), and
their moments about the wheelset's centre, M_j, as the contact tier returns them
(`railjax.vehicle._contact_models`: conical, profile, multi-point; the equations do not branch
on the tier). Per wheelset
    m y_dd = sum_j F_y,j + F_y,susp,   m z_dd = sum_j F_z,j - 2 Q0 + F_z,susp,
    I_z psi_dd = sum_j M_z,j + M_z,susp   [and I_x phi_dd = sum_j M_x,j + M_x,susp where the
    tier makes the roll a degree of freedom; a rigid tier fixes it to the contact geometry],
gravity and the suspension's preload cancelling 2 Q0 - N0 (Q0 the static wheel load).
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from ..contact import CreepCoefficients, ProfileGeometry, reference_creep_coefficients
from ..contact._patches import PatchTable
from .._errors import is_concrete
from ..params import Vehicle
from ..track import Track
from ._contact_models import CONTACT_MODELS, ContactState as ContactState
from ._section_contact import SectionsContact, check_rails_options, resolve_rails
from ._track_models import TRACK_MODEL_TYPES, TRACK_MODELS, build_track_model
from ._layout import ROLL, YAW, Y, Z, Layout, make_layout

CREEP_LAWS = ("linear", "vermeulen_johnson", "polach", "fastsim")
PATCH_CREEP_LAWS = ("polach", "fastsim")  # the laws that need each contact's ellipse: the multi-point tier only
CONTACT_TIERS = ("conical", "profile", "multipoint")
PROFILE_TIERS = ("profile", "multipoint")  # the tiers that read real profiles (and the local gauge)
FLANGE_MODELS = ("smooth", "hard")


def _cross(a, b):
    return jnp.cross(a, b)


class VehicleDynamics(eqx.Module):
    """Right-hand side dy/dt = f(t, y) of a vehicle running at constant speed V over a track.

    **Arguments** (use `VehicleDynamics.build`): vehicle (`Vehicle`), track (`Track`), speed
    V (m/s, may be traced: the speed at t = 0), x0 (m, track position of the vehicle reference
    point at t = 0), deceleration a (m/s^2; V(t) = V - a t, for the ramp method),
    creep_law ("linear" | "vermeulen_johnson" | "polach" | "fastsim", the last two on the
    multi-point tier), flange ("smooth" | "hard"), contact ("conical": the vehicle's conicity
    and contact-angle parameters with a dead-band flange spring; "profile": the rigid contact
    functions of real profiles at the local gauge, default S1002 on 60E1 at 1:40,
    `railjax.contact.ProfileGeometry`, whose flange contact is the profiles' own;
    "multipoint": each wheel's tread and flange patches, `railjax.contact.PatchTable`),
    profile (a `ProfileGeometry`, for the profile tiers), rails (with contact="multipoint": the
    rails as cross-sections along x instead of plain S1002 / 60E1, `resolve_rails`: "default"
    (the default turnout's through route as built, on `Turnout.default(as_built=True)`),
    "uk_crossing", a folder in the S&C layout or a `.slcs` file, a mapping of `SectionRail`s or
    a built `SectionPatchTable`; the tier is then `SectionsContact`, its Omega margins the
    sections' flank onset and check rails along x). The tier is held as `model`
    (`railjax.vehicle._contact_models`).
    """

    vehicle: Vehicle
    track: Track
    speed: Float[Array, ""]
    x0: Float[Array, ""]
    creep_reference: CreepCoefficients
    deceleration: Float[Array, ""]
    model: eqx.Module
    track_model: eqx.Module
    creep_law: str = eqx.field(static=True, default="linear")
    flange: str = eqx.field(static=True, default="smooth")

    @classmethod
    def build(cls, vehicle: Vehicle, track: Track, speed, *, x0=None, creep_law="linear", flange="smooth", deceleration=0.0,
              contact="conical", profile=None, track_model="winkler", track_options=None, rails=None):
        if creep_law not in CREEP_LAWS:
            raise ValueError(f"creep_law = {creep_law!r} is not allowed; choose one of {CREEP_LAWS}.")
        if creep_law in PATCH_CREEP_LAWS and contact != "multipoint":
            raise ValueError(f"creep_law = {creep_law!r} is not allowed with contact = {contact!r}; it needs each patch's "
                             "ellipse: use contact='multipoint', or creep_law 'linear' / 'vermeulen_johnson'.")
        if flange not in FLANGE_MODELS:
            raise ValueError(f"flange = {flange!r} is not allowed; choose one of {FLANGE_MODELS}.")
        if isinstance(track_model, str):
            if track_model not in TRACK_MODELS:
                raise ValueError(f"track_model = {track_model!r} is not allowed; choose one of {TRACK_MODELS}.")
            track_name = track_model
        elif isinstance(track_model, TRACK_MODEL_TYPES):  # built once, e.g. for many runs on one track
            if track_options:
                raise ValueError("track_options are not allowed with a built track model; they are its build's.")
            track_name = track_model.name
        else:
            raise TypeError(f"track_model must be one of {TRACK_MODELS} or a built track model, got "
                            f"{type(track_model).__name__}.")
        if track_name != "winkler" and contact != "multipoint":
            raise ValueError(f"track_model = {track_name!r} is not allowed with contact = {contact!r}: a rail with mass "
                             "needs the contact's own elastic approach between wheel and rail (the multi-point tier's "
                             "Hertz patches); use contact='multipoint', or track_model='winkler'.")
        if rails is not None:
            check_rails_options(rails, contact, profile)
            # the table built in numpy (or a built one passed through `jit`, as the Monte Carlo does)
            model = SectionsContact(resolve_rails(rails, vehicle, track if is_concrete(track.gauge) else None))
        elif contact == "multipoint":
            profile = resolve_profile(contact, profile, track)
            if profile.varies_with_inclination:
                raise ValueError("contact = 'multipoint' holds one rail inclination; the track's inclination varies "
                                 f"({profile.inclinations}): use contact='profile' for such a track.")
            default = ProfileGeometry.default(profile.inclinations[0])
            # by value (static fields), not identity: a table passed through `jit` is a new object
            if (profile.description, profile.nominal_gauge, profile.gauge0, profile.n_gauge) != (
                    default.description, default.nominal_gauge, default.gauge0, default.n_gauge):
                raise ValueError("contact = 'multipoint' runs on the default S1002 / 60E1 profiles; a custom profile "
                                 f"table ({profile.description!r}) is not allowed with it.")
            with jax.ensure_compile_time_eval():  # a table built inside a trace (its first use) is numpy's, not traced
                patches = PatchTable.default(profile.inclinations[0])
            model = CONTACT_MODELS[contact](profile=profile, patches=patches)
        else:
            profile = resolve_profile(contact, profile, track)
            model = CONTACT_MODELS[contact]() if profile is None else CONTACT_MODELS[contact](profile=profile)
        if x0 is None:
            x0 = track.x_start + rear_overhang(vehicle)
        return cls(
            vehicle=vehicle,
            track=track,
            speed=jnp.asarray(speed, dtype=float),
            x0=jnp.asarray(x0, dtype=float),
            creep_reference=reference_creep_coefficients(vehicle),
            deceleration=jnp.asarray(deceleration, dtype=float),
            model=model,
            track_model=(build_track_model(track_model, track, **(track_options or {})) if isinstance(track_model, str) else track_model),
            creep_law=creep_law,
            flange=flange,
        )

    @property
    def contact(self) -> str:
        """The contact tier's name ("conical" | "profile" | "multipoint")."""
        return self.model.name

    @property
    def profile(self) -> ProfileGeometry | None:
        """The rigid profile table of the profile tiers (None on the conical tier)."""
        return self.model.profile

    @property
    def patches(self) -> PatchTable | None:
        """The multi-point tier's patch table (None on the others)."""
        return self.model.patches

    # ------------------------------------------------------------------ static structure
    @property
    def layout(self) -> Layout:
        return make_layout(self.vehicle.layout, wheelset_roll=self.model.roll_is_dof)

    @property
    def n_dof(self) -> int:
        return self.layout.n_dof

    @property
    def state_size(self) -> int:
        """Length of the state y = (q, q_dot, track states): 2 n_dof + the track model's states."""
        return 2 * self.layout.n_dof + self.track_model.n_states

    def initial_track_states(self) -> Float[Array, "s"]:
        """The track model's states at the static equilibrium under the vehicle at t = 0."""
        return self.track_model.initial_states(self)

    # ------------------------------------------------------------------ geometry of bodies
    def body_x_offsets(self) -> Float[Array, "bodies"]:
        return body_x_offsets(self.vehicle)

    def mass_vector(self) -> Float[Array, "dof"]:
        v = self.vehicle
        table = {
            "body": (v.body_mass, v.body_mass, v.body_mass, v.body_roll_inertia, v.body_pitch_inertia, v.body_yaw_inertia),
            "bogie": (v.bogie_mass, v.bogie_mass, v.bogie_mass, v.bogie_roll_inertia, v.bogie_pitch_inertia, v.bogie_yaw_inertia),
            "wheelset": (v.wheelset_mass,) * 3 + (v.wheelset_roll_inertia, v.wheelset_roll_inertia, v.wheelset_yaw_inertia),
        }
        lay = self.layout
        return jnp.stack([table[lay.bodies[i].inertia_of][c] for i, c in zip(lay.dof_body, lay.dof_component)])

    def _elements(self, offsets):
        """Attachment points (n, 3) on the lower and upper body, stiffness and damping (n, 3),
        and the static preload (n,) of each element, N (the weight it carries)."""
        v = self.vehicle
        lay = self.layout
        r_lo, r_up, k, c, pre = [], [], [], [], []
        zero = jnp.zeros(())
        g = v.gravity
        primary_preload = g * (0.5 * v.body_mass + v.bogie_mass) / 4.0  # per axle box
        secondary_preload = g * v.body_mass / 4.0  # per bogie side
        for e in lay.elements:
            dx = offsets[e.lower] - offsets[e.upper]
            if e.kind == "primary":
                d = e.side * v.primary_half_spacing
                r_lo.append(jnp.stack([zero, d, zero]))
                r_up.append(jnp.stack([dx, d, -v.bogie_to_primary_height]))
                k.append(jnp.stack([v.primary_kx, v.primary_ky, v.primary_kz]))
                c.append(jnp.stack([v.primary_cx, v.primary_cy, v.primary_cz]))
                pre.append(primary_preload)
            else:
                d = e.side * v.secondary_half_spacing
                r_lo.append(jnp.stack([zero, d, v.secondary_to_bogie_height]))
                r_up.append(jnp.stack([dx, d, -v.body_to_secondary_height]))
                k.append(jnp.stack([v.secondary_kx, v.secondary_ky, v.secondary_kz]))
                c.append(jnp.stack([v.secondary_cx, v.secondary_cy, v.secondary_cz]))
                pre.append(secondary_preload)
        return jnp.stack(r_lo), jnp.stack(r_up), jnp.stack(k), jnp.stack(c), jnp.stack(pre)

    def speed_at(self, t):
        """Forward speed V(t) = V0 - a t, m/s."""
        return self.speed - self.deceleration * t

    def position_at(self, t):
        """Track position of the vehicle reference point, x0 + V0 t - a t^2 / 2, m."""
        return self.x0 + self.speed * t - 0.5 * self.deceleration * t * t

    # ------------------------------------------------------------------ the model
    def side_margins(self, t, q) -> Float[Array, "w 4"]:
        """Distance of each wheelset to each of its four contact limits, m (>= 0: clear):
        left flange to the left running rail g - u, left check rail c_l - u, right flange to
        the right running rail g + u, right check rail c_r + u, with g = (G(x) - S_w) / 2 the
        flangeway clearance and c the check-rail clearances at the wheelset's x.

        Each is a smooth function of t and the positions q, unlike their minimum
        (`ContactState.margin`), so its minimum over a crossing can be refined between saved
        instants (`railjax.stability.refined_minimum`).
        """
        x_ws = self.position_at(t) + self.body_x_offsets()[self.layout.wheelsets]
        tp = self.track.at(x_ws)
        onset, check = self.model.side_limits(self, tp, x_ws)  # the tier's (along x on the sections)
        return _sides(onset, check, q[self._wheelset_lateral_dofs()] - tp.alignment)

    def side_margins_and_rates(self, t, y) -> tuple[Float[Array, "w 4"], Float[Array, "w 4"]]:
        """`side_margins` at time t (s) and state y = (q, dq/dt), and their time derivatives (m/s):
        d/dt of each margin from one track lookup and its slopes along x (dx/dt = V(t)),

            d(onset - u)/dt = d(onset)/dG V G'(x) [+ d(onset)/d(inclination) V i'(x)] - (dy/dt - V y_c'(x)),
            d(c - u)/dt = V c'(x) - (dy/dt - V y_c'(x)),

        (y_c the alignment, c a check-rail clearance; the right-hand margins with +u). The same
        as the forward-mode derivative of `side_margins` along (1, dq/dt) (checked in
        tests/test_extremum.py), without pushing tangents through the whole track lookup, and
        from `Track.limits_at`, which interpolates only the fields that bound the lateral travel:
        the Monte Carlo's refined minimum evaluates this at `REFINE_SUBSTEPS` points per solver step."""
        n = self.layout.n_dof
        ws = self.layout.wheelsets
        lateral = self._wheelset_lateral_dofs()
        V = self.speed_at(t)
        x_ws = self.position_at(t) + self.body_x_offsets()[ws]
        tp = self.track.limits_at(x_ws)
        u = y[lateral] - tp.alignment
        ud = y[n + lateral] - V * tp.alignment_slope
        # the tier's limits (the onset at the local gauge and inclination, or along x on the
        # sections) and their rates: d/dt = V d/dx along x, the gauge's, the check clearances'
        # and the inclination's
        incl = self.model.inclination(tp)
        primals = [x_ws, tp.gauge, tp.check_clearance]
        tangents = [jnp.broadcast_to(V, x_ws.shape), V * tp.gauge_slope, V * tp.check_clearance_slope]
        if incl is not None:
            primals.append(incl)
            tangents.append(V * tp.inclination_slope)

        def limits(x, g, c, *i):
            return self.model.side_limits(self, tp, x, gauge=g, track_check=c, inclination=i[0] if i else None)

        (onset, check), (onset_rate, check_rate) = jax.jvp(limits, tuple(primals), tuple(tangents))
        # the margins are linear in (onset, check clearance, u): their rates are the same combination of the rates
        return _sides(onset, check, u), _sides(onset_rate, check_rate, ud)

    def _wheelset_lateral_dofs(self) -> np.ndarray:
        """Index in q of each wheelset's lateral displacement (static)."""
        lay = self.layout
        return np.array([lay.dof_index(lay.bodies[w].name, "y") for w in lay.wheelsets], dtype=np.int32)

    def lateral_displacement(self, t, q) -> Float[Array, "w"]:
        """Each wheelset's lateral displacement relative to the track centre line u, m."""
        tp = self.track.at(self.position_at(t) + self.body_x_offsets()[self.layout.wheelsets])
        return q[self._wheelset_lateral_dofs()] - tp.alignment

    def _suspension_wrench(self, pose, rate) -> Float[Array, "bodies 6"]:
        """Forces and moments of every primary and secondary element on the bodies (module
        docstring), with the preload's moment at the rotated attachment points."""
        lay = self.layout
        r_lo, r_up, kk, cc, preload = self._elements(self.body_x_offsets())
        lo = jnp.asarray([e.lower for e in lay.elements])
        up = jnp.asarray([e.upper for e in lay.elements])
        d_lo = pose[lo, :3] + _cross(pose[lo, 3:], r_lo)
        d_up = pose[up, :3] + _cross(pose[up, 3:], r_up)
        v_lo = rate[lo, :3] + _cross(rate[lo, 3:], r_lo)
        v_up = rate[up, :3] + _cross(rate[up, 3:], r_up)
        force = kk * (d_up - d_lo) + cc * (v_up - v_lo)  # on the lower body
        wrench = jnp.zeros(pose.shape, dtype=pose.dtype)
        wrench = wrench.at[lo].add(jnp.concatenate([force, _cross(r_lo, force)], axis=-1))
        wrench = wrench.at[up].add(jnp.concatenate([-force, _cross(r_up, -force)], axis=-1))
        # the preload (constant, vertical) acting at rotated attachment points: the moment
        # (theta x r) x F, e.g. -m g h per radian of body roll on its secondary springs
        f_pre = preload[:, None] * jnp.array([0.0, 0.0, 1.0])  # upward on the upper body
        wrench = wrench.at[up, 3:].add(_cross(_cross(pose[up, 3:], r_up), f_pre))
        return wrench.at[lo, 3:].add(_cross(_cross(pose[lo, 3:], r_lo), -f_pre))

    def reference_height(self) -> Float[Array, ""]:
        """Multi-point tier: the axle centre's height above the undeflected rails at the static
        equilibrium on the approach, m (`MultipointContact.reference_height`)."""
        return self.model.reference_height(self)

    def evaluate(self, t, y) -> tuple[Float[Array, "dof2"], ContactState]:
        """dy/dt and the contact state at time t (s) and state y: the suspension's wrench and
        the contact tier's forces of the rails on the wheels (module docstring)."""
        v, lay = self.vehicle, self.layout
        n = lay.n_dof
        q, qd, track_states = y[:n], y[n:2 * n], y[2 * n:]
        nb = len(lay.bodies)
        ws = lay.wheelsets
        V = self.speed_at(t)

        # track under each wheelset
        x_ws = self.position_at(t) + self.body_x_offsets()[ws]
        tp = self.track.at(x_ws)
        pose = jnp.zeros((nb, 6), dtype=y.dtype).at[lay.dof_body, lay.dof_component].set(q)
        rate = jnp.zeros((nb, 6), dtype=y.dtype).at[lay.dof_body, lay.dof_component].set(qd)
        u = pose[ws, Y] - tp.alignment
        ud = rate[ws, Y] - V * tp.alignment_slope
        psi_rel = pose[ws, YAW] - tp.alignment_slope  # yaw relative to the track: enters the lateral creepage

        pose, rate, geometry = self.model.wheelset_pose(self, t, tp, pose, rate, u, ud)
        wrench = self._suspension_wrench(pose, rate)
        support = self.track_model.support(self, t, tp, x_ws, track_states)
        contact = self.model.wheel_forces(self, t, tp, pose, rate, wrench, geometry, u, ud, psi_rel, support)
        # both wheels' forces on the wheelset, less its static load (gravity and the suspension's
        # preload cancel the rest); only the components that are degrees of freedom act
        static = jnp.array([0.0, 0.0, 2.0]) * v.static_wheel_load
        wrench = wrench.at[ws, :3].add(contact.force.sum(axis=1) - static).at[ws, 3:].add(contact.moment.sum(axis=1))
        acceleration = wrench[lay.dof_body, lay.dof_component] / self.mass_vector()
        state = contact.state
        rail_mass = self.track_model.added_mass(self, x_ws)
        if rail_mass is not None:  # rail mass moving with each wheel's contact point
            acceleration, contact_accel = self._with_rail_mass(acceleration, wrench, rail_mass)
            # the wheel-rail force: the support's force plus the rail mass's inertia, P = F - m (z'' + s b phi'')
            state = state._replace(normal_load=state.normal_load - rail_mass * contact_accel)
        # the rails under the wheels' loads (their vertical forces on the rails, down)
        track_rate = self.track_model.derivative(self, t, x_ws, track_states, contact.force[..., 2])
        return jnp.concatenate([qd, acceleration, track_rate]), state

    def _with_rail_mass(self, acceleration, wrench, rail_mass):
        """The wheelsets' vertical and roll accelerations with rail masses m_j (w, 2) moving with
        the contact points at (s_j b, 0): their kinetic energy sum_j m_j (z' + s_j b phi')^2 / 2
        adds [[m_l + m_r, b (m_l - m_r)], [b (m_l - m_r), b^2 (m_l + m_r)]] to the wheelset's
        (z, roll) mass matrix, solved per wheelset (the roll a degree of freedom). Returns the
        accelerations and each contact point's vertical acceleration z'' + s_j b phi'' (w, 2), m/s^2."""
        lay, v = self.layout, self.vehicle
        names = [lay.bodies[w].name for w in lay.wheelsets]
        iz = np.array([lay.dof_index(nm, "z") for nm in names])
        ir = np.array([lay.dof_index(nm, "roll") for nm in names])
        b = v.contact_half_distance
        m_l, m_r = rail_mass[:, 0], rail_mass[:, 1]
        f_z, m_x = wrench[lay.wheelsets, Z], wrench[lay.wheelsets, ROLL]
        m11 = v.wheelset_mass + m_l + m_r
        m12 = b * (m_l - m_r)
        m22 = v.wheelset_roll_inertia + b * b * (m_l + m_r)
        det = m11 * m22 - m12 * m12
        z_dd, phi_dd = (m22 * f_z - m12 * m_x) / det, (m11 * m_x - m12 * f_z) / det
        side = jnp.array([1.0, -1.0])
        return (acceleration.at[iz].set(z_dd).at[ir].set(phi_dd),
                z_dd[:, None] + side * b * phi_dd[:, None])

    def __call__(self, t, y, args=None):
        return self.evaluate(t, y)[0]


def _sides(onset, check, u) -> Float[Array, "w 4"]:
    """The four side margins (`VehicleDynamics.side_margins`) from the two-point onsets and
    check-rail clearances (w, 2) and the lateral displacements u (w,)."""
    return jnp.stack([onset[:, 0] - u, check[:, 0] - u, onset[:, 1] + u, check[:, 1] + u], axis=-1)


MAX_TABULATED_INCLINATIONS = 4
"""Most distinct rail inclinations of a track for which the default profile tables are built."""


def resolve_profile(contact: str, profile=None, track=None):
    """The ProfileGeometry of contact="profile" (the default S1002 / 60E1 table when none is
    given), None for the conical tier; checked before any tracing. The one place every entry
    point (simulate, monte_carlo, the critical speeds) resolves its contact tier.

    With a track whose rail inclination varies (`Track.inclination`), the default table is
    built at each of its distinct inclinations (at most `MAX_TABULATED_INCLINATIONS`); a given
    table must hold the track's inclinations (one inclination: exactly it; several: a range
    that covers the track's, linear in between)."""
    if contact not in CONTACT_TIERS:
        raise ValueError(f"contact = {contact!r} is not allowed; choose one of {CONTACT_TIERS}.")
    if contact == "conical":
        if profile is not None:
            raise ValueError("profile is given but contact = 'conical'; pass contact='profile' to use it.")
        return None
    if profile is not None and not isinstance(profile, ProfileGeometry):
        raise TypeError(f"profile must be a railjax.contact.ProfileGeometry, got {type(profile).__name__}.")
    wanted = _track_inclinations(track)
    if profile is None:
        if wanted is not None and len(wanted) > MAX_TABULATED_INCLINATIONS:
            raise ValueError(f"the track's rail inclination takes {len(wanted)} distinct values ({wanted[:6]}...); at "
                             f"most {MAX_TABULATED_INCLINATIONS} are tabulated: give the panels' inclinations as steps "
                             "(the track's interpolation makes the transitions).")
        return ProfileGeometry.default() if wanted is None else ProfileGeometry.default(wanted)
    if wanted is None and profile.varies_with_inclination and track is not None and is_concrete(track.gauge):
        raise ValueError(f"the profile table holds the inclinations {profile.inclinations}, but the track gives none; "
                         "set Track.inclination (a slope along x) or use a table of one inclination.")
    if wanted is not None:
        have = profile.inclinations
        ok = (all(abs(w - have[0]) < 1e-9 for w in wanted) if len(have) == 1
              else have[0] - 1e-9 <= wanted[0] and wanted[-1] <= have[-1] + 1e-9)
        if not ok:
            raise ValueError(f"the track's rail inclination takes {wanted}, but the profile table holds {have}; build it "
                             f"with ProfileGeometry.build(inclination={wanted}).")
    check_gauge_in_table(profile, track)
    return profile


GAUGE_STD_COVER = 3.0
"""How many standard deviations of the Monte Carlo's random gauge the profile table must cover
on either side of the track's nominal gauge (`check_gauge_in_table`)."""


def check_gauge_in_table(profile, track, std: float = 0.0) -> None:
    """ValueError where a concrete track's gauge, widened by `GAUGE_STD_COVER` standard
    deviations `std` (m) of a random gauge each way, leaves the profile table's gauge range:
    outside it the contact functions would be held at the table's edge (the gauge acts no more)."""
    gauge = getattr(track, "gauge", None)
    if profile is None or gauge is None or not is_concrete(gauge):
        return
    g = np.asarray(gauge, dtype=float)
    lo, hi = profile.gauge0, profile.gauge0 + (profile.n_gauge - 1) * profile.gauge_step
    spread = GAUGE_STD_COVER * std
    g_min, g_max = float(g.min()) - spread, float(g.max()) + spread
    if g_min < lo - 1e-9 or g_max > hi + 1e-9:
        random = f" and {GAUGE_STD_COVER:g} std of the random gauge ({std * 1e3:g} mm)" if std else ""
        fits = max(min(g.min() - lo, hi - g.max()), 0.0) / GAUGE_STD_COVER
        raise ValueError(
            f"the track's gauge, {g.min() * 1e3:.1f} to {g.max() * 1e3:.1f} mm{random}, reaches {g_min * 1e3:.1f} to "
            f"{g_max * 1e3:.1f} mm, which is not allowed with this profile table: it holds {lo * 1e3:.0f} to {hi * 1e3:.0f} mm "
            "(outside, the contact functions would be held at its edge); build one that covers it, "
            "ProfileGeometry.build(gauges=(G_min, G_max)) in m, and pass it as profile="
            + (f", or give a gauge std of at most {fits * 1e3:.2f} mm" if std else ""))


def _track_inclinations(track) -> tuple | None:
    """The distinct rail inclinations of a concrete track with an inclination field, else None."""
    value = getattr(track, "inclination", None)
    if value is None or not is_concrete(value):
        return None
    return tuple(float(v) for v in np.unique(np.round(np.asarray(value, dtype=float), 12)))


def body_x_offsets(vehicle: Vehicle) -> Float[Array, "bodies"]:
    """Position of each body along the vehicle, relative to its reference point (body centre), m:
    bogie_sign * half_bogie_distance + axle_sign * half_wheelbase."""
    lay = make_layout(vehicle.layout)
    bogie = jnp.array([b.bogie_sign for b in lay.bodies])
    axle = jnp.array([b.axle_sign for b in lay.bodies])
    return bogie * vehicle.half_bogie_distance + axle * vehicle.half_wheelbase


def wheelset_x_offsets(vehicle: Vehicle) -> Float[Array, "w"]:
    """Position of each wheelset relative to the vehicle reference point, m."""
    return body_x_offsets(vehicle)[make_layout(vehicle.layout).wheelsets]


def rear_overhang(vehicle: Vehicle):
    """Distance from the vehicle reference point back to the rearmost wheelset, m."""
    return -jnp.min(wheelset_x_offsets(vehicle))


def wheelbase_span(vehicle: Vehicle):
    """Distance from the rearmost to the foremost wheelset, m."""
    offs = wheelset_x_offsets(vehicle)
    return jnp.max(offs) - jnp.min(offs)
