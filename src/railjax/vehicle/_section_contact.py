"""The multi-point contact on rails given as cross-sections along x (a switch, a crossing).

`SectionsContact` is the multi-point tier (`MultipointContact`, `_contact_models.py`) with each
wheel's candidate patches read from a `railjax.contact._section_table.SectionPatchTable` at the
wheelset's position x: per side (left, right: a turnout's rails differ) the patches of every
rail head under the wheel (stock and switch rail; wing rail and nose), each with its Hertz
approach in series with the rail support (`railjax.contact.wheelset_patch_contact`, unchanged).
The load transfer stock -> switch rail and wing rail -> nose, the wheel's dip at the crossing and
the lateral kicks of the rolling-radius changes come from the sections' geometry; the patches'
rates carry the term V d(field)/dx of the wheel moving along x at V.

Frames and datum: each side in its own frame (`_patches.py`): d = s_j u - (G - G0) / 2 (a gauge
deviation moves each rail by half of it; G0 the table's `nominal_gauge`), phi = s_j (roll -
cross-level). The axle centre's height is measured above each side's rail datum: the sections'
plain-rail station (each rail's first station), where the centred wheel's highest patch carries
the static load Q0 on the rail statically deflected (`reference_height`, per side).

Omega's margins (the paper's: each wheel in one-point contact on its running surface):
  * the two-point onset per side along x, `SectionPatchTable.onset`: the displacement at which
    a patch in the wheel's flange zone (a flank: flange on a gauge face, switch rail, wing rail
    or nose) first reaches the rigid wheel's running patch; a tread-to-tread transfer is no exit;
    in u: onset_j = d*_j(x) + (G - G0) / 2 (margins onset_l - u and onset_r + u);
  * check rails (guidance), reported separately: the sections' check rail's clearance to the
    flange back at d = 0 (`SectionPatchTable.check_clearance`) in the Track's convention (the
    play to each side: a check rail on the left rail limits the play to the right, c_r =
    c_left(x) - (G - G0) / 2, and the reverse), with the Track's own check clearances where
    closer; both act, as in the multi-point tier, as dead-band springs on the flange backs.
`side_limits(dyn, tp, x)` gives both (the onset needs x: `two_point_onset` takes it as `x=`).
"""

from __future__ import annotations

import functools
from pathlib import Path
from typing import ClassVar

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from ..contact import flange_margin
from ..contact._hertz import reduced_modulus
from ..contact._patches import wheelset_patch_contact
from ..contact._profile_geometry import HALF_CONTACT_DISTANCE, NOMINAL_RADIUS
from ..contact._section_table import SectionPatchTable
from ..track._sections import SectionRail, uk_crossing
from ._contact_models import ContactState, WheelForces, _check_rail_springs, tp_x
from ._layout import ROLL, YAW, Z

_SIDE = np.array([1.0, -1.0])
RAIL_KEYS = ("left", "right", "check_left", "check_right")
"""The keys of a mapping of rails (`build_sections_contact`): the running rails under the left and
right wheels and, optionally, a check rail in the frame of either."""


class SectionsContact(eqx.Module):
    """The multi-point tier on rails given as cross-sections (module docstring): the patches of
    `patches` (a `SectionPatchTable`) at each wheelset's x; the wheelsets' roll a degree of freedom.
    The interface of `MultipointContact` (`wheelset_pose`, `wheel_forces`, `two_point_onset`,
    `inclination`, `reference_height`), with `side_limits` for Omega's margins along x."""

    patches: SectionPatchTable
    name: ClassVar[str] = "sections"
    roll_is_dof: ClassVar[bool] = True
    profile: ClassVar[None] = None

    def inclination(self, tp):
        """None: the sections carry their own rail inclination."""
        return None

    def reference_height(self, dyn) -> Float[Array, "2"]:
        """Each side's axle-centre height above its rail datum at the static equilibrium on the
        plain rail (m, (2,)): h0 - delta0 / cos(theta0) - w_static, with (h0, theta0, kappa0) the
        centred wheel's highest patch at the side's datum station (`SectionPatchTable.datum`),
        delta0 = kappa0 (Q0 / cos(theta0) / E*)^(2/3) its Hertz approach under Q0 (Johnson 1985,
        eq. 4.40) and w_static the track model's static deflection (Q0 / k_ref for the Winkler
        spring): the multi-point tier's `reference_height`, per side."""
        v = dyn.vehicle
        h0, theta0, kappa0 = (jnp.asarray(a) for a in np.asarray(self.patches.datum, float).T)
        e_star = reduced_modulus(v.youngs_modulus, v.poisson_ratio)
        approach = kappa0 * jnp.cbrt(v.static_wheel_load / jnp.cos(theta0) / e_star) ** 2
        return h0 - approach / jnp.cos(theta0) - dyn.track_model.static_deflection(dyn)

    def wheelset_pose(self, dyn, t, tp, pose, rate, u, ud):
        return pose, rate, None

    def two_point_onset(self, dyn, tp, gauge=None, inclination=None, *, x=None) -> Float[Array, "w 2"]:
        """The lateral displacement u towards each rail (m, (w, 2): left, right) at which a flank
        patch first touches, at the wheelsets' track positions x (m, (w,)): d*_j(x) + (G - G0) / 2."""
        if x is None:
            raise ValueError("x = None is not allowed for SectionsContact.two_point_onset: the onset varies along the "
                             "sections; pass the wheelsets' track positions x (m), as side_limits does")
        gauge = tp.gauge if gauge is None else gauge
        return self.patches.onset(x) + 0.5 * (gauge - self.patches.nominal_gauge)[..., None]

    def check_clearance(self, dyn, tp, x, gauge=None, track_check=None) -> Float[Array, "w 2"]:
        """The check rails' play to the left and to the right (m, (w, 2), the Track's convention):
        the sections' check rails (module docstring) and the Track's, the closer of the two."""
        gauge = tp.gauge if gauge is None else gauge
        track_check = tp.check_clearance if track_check is None else track_check
        c = self.patches.check_clearance(x)
        half = 0.5 * (gauge - self.patches.nominal_gauge)
        sections = jnp.stack([c[..., 1] - half, c[..., 0] - half], axis=-1)  # right-side rail -> play to the left
        return jnp.minimum(track_check, sections)

    def side_limits(self, dyn, tp, x, gauge=None, track_check=None, inclination=None):
        """(two-point onset, check-rail play), each (w, 2) m, at the wheelsets' track positions x:
        the limits of Omega's four side margins (`VehicleDynamics.side_margins`: onset_l - u,
        c_l - u, onset_r + u, c_r + u), read along x (the sections carry their own inclination:
        `inclination` is not used)."""
        return (self.two_point_onset(dyn, tp, gauge, x=x), self.check_clearance(dyn, tp, x, gauge, track_check))

    def wheel_forces(self, dyn, t, tp, pose, rate, wrench, geometry, u, ud, psi_rel, support) -> WheelForces:
        v = dyn.vehicle
        ws = dyn.layout.wheelsets
        V = dyn.speed_at(t)
        side = jnp.asarray(_SIDE)
        x_ws = tp_x(dyn, t)
        tab = self.patches.at(x_ws, V)  # the wheels move along x at V: the x-rate term in the patches' rates
        g0 = self.patches.nominal_gauge
        roll, roll_rate = pose[ws, ROLL], rate[ws, ROLL]
        z_ws, zd_ws, psid_ws = pose[ws, Z], rate[ws, Z], rate[ws, YAW]
        d = side * u[:, None] - 0.5 * (tp.gauge - g0)[:, None]
        d_rate = side * ud[:, None] - 0.5 * (V * tp.gauge_slope)[:, None]
        phi = side * (roll - tp.cross_level)[:, None]
        phi_rate = side * (roll_rate - V * tp.cross_level_rate)[:, None]
        datum = jnp.broadcast_to(self.reference_height(dyn), d.shape)
        height = datum + (z_ws - tp.vertical)[:, None] + support.deflection
        height_rate = (zd_ws - V * tp.vertical_rate)[:, None] + support.deflection_rate
        contact = wheelset_patch_contact(
            tab, d, phi, height, d_rate=d_rate, phi_rate=phi_rate, height_rate=height_rate, speed=V,
            lateral_velocity=ud, vertical_velocity=height_rate, roll_rate=roll_rate, yaw=psi_rel, yaw_rate=psid_ws,
            stiffness=support.stiffness, damping=support.damping, youngs_modulus=v.youngs_modulus,
            poisson_ratio=v.poisson_ratio, friction=v.friction_coefficient, creep_law=dyn.creep_law,
        )
        onset, check = self.side_limits(dyn, tp, x_ws)
        # check rails on the flange backs (guidance, not a patch): dead-band springs at the play,
        # acting at the wheel's height below the axle, roll moment r0 F_y (the multi-point tier's)
        flange = _check_rail_springs(dyn, u, ud, check)
        zero = jnp.zeros_like(flange)
        force = contact.force + jnp.stack([zero, flange, zero], axis=-1)
        moment = contact.moment + jnp.stack([v.wheel_radius * flange, zero, zero], axis=-1)
        clearance = jnp.minimum(onset, check)
        state = ContactState(
            x=x_ws, u=u, clearance=clearance, margin=flange_margin(u, clearance[:, 0], clearance[:, 1]),
            normal_load=contact.force[..., 2],
            creep_lateral=jnp.sum(contact.creep_lateral * jnp.cos(contact.patches.angle), axis=-1),
            creep_longitudinal=contact.force[..., 0], flange=flange, lateral_force=force[..., 1].sum(-1),
            wheel_lateral=force[..., 1], rail_deflection=support.deflection + contact.rail_deflection,
        )
        return WheelForces(force, moment, state)

    def patch_contact(self, dyn, t, y):
        """The patches' `WheelContact` (normal force per patch, ...) at time t and state y: what
        `wheel_forces` computes, for diagnostics (which head carries the load)."""
        return _patch_contact(self, dyn, t, y)


def _patch_contact(model: SectionsContact, dyn, t, y):
    from ._layout import Y

    lay = dyn.layout
    n = lay.n_dof
    ws = lay.wheelsets
    V = dyn.speed_at(t)
    x_ws = tp_x(dyn, t)
    tp = dyn.track.at(x_ws)
    nb = len(lay.bodies)
    pose = jnp.zeros((nb, 6)).at[lay.dof_body, lay.dof_component].set(y[:n])
    rate = jnp.zeros((nb, 6)).at[lay.dof_body, lay.dof_component].set(y[n:2 * n])
    u = pose[ws, Y] - tp.alignment
    ud = rate[ws, Y] - V * tp.alignment_slope
    support = dyn.track_model.support(dyn, t, tp, x_ws, y[2 * n:])
    side = jnp.asarray(_SIDE)
    g0 = model.patches.nominal_gauge
    v = dyn.vehicle
    d = side * u[:, None] - 0.5 * (tp.gauge - g0)[:, None]
    phi = side * (pose[ws, ROLL] - tp.cross_level)[:, None]
    height = jnp.broadcast_to(model.reference_height(dyn), d.shape) + (pose[ws, Z] - tp.vertical)[:, None] + support.deflection
    height_rate = (rate[ws, Z] - V * tp.vertical_rate)[:, None] + support.deflection_rate
    return wheelset_patch_contact(
        model.patches.at(x_ws, V), d, phi, height, d_rate=side * ud[:, None] - 0.5 * (V * tp.gauge_slope)[:, None],
        phi_rate=side * (rate[ws, ROLL] - V * tp.cross_level_rate)[:, None], height_rate=height_rate, speed=V,
        lateral_velocity=ud, vertical_velocity=height_rate, roll_rate=rate[ws, ROLL],
        yaw=pose[ws, YAW] - tp.alignment_slope, yaw_rate=rate[ws, YAW], stiffness=support.stiffness,
        damping=support.damping, youngs_modulus=v.youngs_modulus, poisson_ratio=v.poisson_ratio,
        friction=v.friction_coefficient, creep_law=dyn.creep_law)


def uk_crossing_rails() -> dict[str, SectionRail]:
    """The S&C benchmark's UK crossing as a panel's rails (`railjax.track._sections.uk_crossing`):
    the crossing (wing rails and nose) under the right wheel, the opposite stock rail under the
    left one with the through route's check rail in its frame."""
    rails = uk_crossing()
    return {"left": rails["OppositeStockRail"], "right": rails["Crossing"], "check_left": rails["CheckRail_Thr"]}


def build_sections_contact(rails, vehicle=None, **table_options) -> SectionsContact:
    """The multi-point contact on rails given as cross-sections, for `VehicleDynamics`.

    **Arguments:** rails: a built `SectionPatchTable`, or a mapping with "left" and "right"
    (`SectionRail`s, kind "running": the rails under the left and right wheel) and optionally
    "check_left" / "check_right" (kind "check"), or "uk_crossing" (the S&C benchmark's crossing,
    `uk_crossing_rails`); vehicle: a `railjax.Vehicle` whose wheel radius r0 and contact half
    distance b the table is built with (and a built table is checked against); table_options:
    `SectionPatchTable.build`'s (x_offset, x_range, the node grid, along_x, ...).
    Built in numpy: call outside a trace (or under `jax.ensure_compile_time_eval`)."""
    from .._errors import is_concrete

    geometry = {}
    if vehicle is not None and is_concrete(vehicle.wheel_radius) and is_concrete(vehicle.contact_half_distance):
        geometry = {"radius": float(np.asarray(vehicle.wheel_radius)),
                    "half_distance": float(np.asarray(vehicle.contact_half_distance))}
    if isinstance(rails, SectionPatchTable):
        if table_options:
            raise ValueError(f"table options {sorted(table_options)} are not allowed with a built SectionPatchTable; "
                             "they are its build's")
        for name, want in geometry.items():
            have = getattr(rails, name)
            if abs(have - want) > 1e-12:
                raise ValueError(f"the table's {name} = {have:g} m is not allowed with this vehicle's {want:g} m; build "
                                 f"the table with {name}={want:g}")
        return SectionsContact(rails)
    if isinstance(rails, str):
        if rails != "uk_crossing":
            raise ValueError(f"rails = {rails!r} is not allowed; give 'uk_crossing', a SectionPatchTable or a mapping "
                             f"with keys {RAIL_KEYS}")
        rails = uk_crossing_rails()
    if not hasattr(rails, "keys"):
        raise TypeError(f"rails must be a SectionPatchTable, 'uk_crossing' or a mapping with keys {RAIL_KEYS}, got "
                        f"{type(rails).__name__}")
    unknown = sorted(set(rails) - set(RAIL_KEYS))
    missing = [k for k in ("left", "right") if k not in rails]
    if unknown or missing:
        raise ValueError(f"rails with keys {sorted(rails)} are not allowed; give 'left' and 'right' (running rails) and "
                         f"optionally 'check_left', 'check_right' (check rails)")
    for name in geometry:
        if name in table_options:
            raise ValueError(f"{name} is not allowed in the table options with a vehicle; it is the vehicle's")
    table = SectionPatchTable.build(rails["left"], rails["right"], check_left=rails.get("check_left"),
                                    check_right=rails.get("check_right"), **geometry, **table_options)
    return SectionsContact(table)


def check_rails_options(rails, contact: str, profile) -> None:
    """The options that go with `rails=` (`VehicleDynamics.build`, `monte_carlo`), checked before
    any table is built or traced: the sections run on the multi-point tier and carry the profiles."""
    if contact != "multipoint":
        raise ValueError(f"rails are not allowed with contact = {contact!r}; the rails as cross-sections run on "
                         "the multi-point tier's patches: use contact='multipoint'")
    if profile is not None:
        raise ValueError("profile is not allowed with rails; the sections carry the rail profiles (and the wheel is "
                         "the table's)")


RAILS_NAMES = ("default", "uk_crossing")
"""The named rails of `resolve_rails` (`VehicleDynamics.build(rails=...)`)."""


def rails_from_path(path, *, unit: str = "m", origin: tuple = (0.75, 0.0)) -> dict[str, SectionRail]:
    """A panel's rails from a folder in the S&C benchmark's layout or a CONTACT `.slcs` file, as a
    mapping for `build_sections_contact` (as `railjax contact --rails` reads them): in a folder
    the running rail named Opposite... lies under the left wheel, the other under the right, a
    CheckRail... faces the left wheel's flange back; a `.slcs` file is the right rail, the left
    wheel running on its first slice (a plain rail of that profile). A missing left rail is the
    right rail's first station throughout."""
    from ..track._sections import read_sc_layout, read_slcs

    path = Path(path)
    if path.is_dir():
        rails = read_sc_layout(path, unit=unit, origin=origin)
    elif path.is_file() and path.suffix.lower() == ".slcs":
        rails = {"Crossing": read_slcs(path, unit=unit, origin=origin)}
    else:
        kind = "no such file or folder" if not path.exists() else "neither a folder nor a .slcs file"
        raise ValueError(f"rails = {str(path)!r}: {kind}; give 'default', 'uk_crossing', a folder in the S&C benchmark's "
                         "layout (SectionPosition<Name>.txt) or a CONTACT slices file (.slcs)")
    running = {k: v for k, v in rails.items() if v.kind == "running"}
    check = [v for v in rails.values() if v.kind == "check"]
    left = [k for k in running if "opposite" in k.lower()]
    right = [k for k in running if k not in left]
    if len(right) != 1 or len(left) > 1 or len(check) > 1:
        raise ValueError(f"rails = {str(path)!r}: the running rails {sorted(running)} and check rails "
                         f"{sorted(v.name for v in check)} are not allowed; give one running rail (the right), optionally "
                         "one named Opposite... (the left) and one CheckRail... (facing the left wheel's flange back)")
    r = running[right[0]]
    ends = r.x[[0, -1]] if r.n_stations > 1 else r.x
    l = running[left[0]] if left else SectionRail.uniform(r.profiles[0], ends, origin=r.origin, inclination=r.inclination,
                                                          name=f"{r.name} (first station)")
    out = {"left": l, "right": r}
    if check:
        out["check_left"] = check[0]
    return out


def resolve_rails(rails, vehicle=None, track=None):
    """The `SectionPatchTable` of `rails` for `VehicleDynamics.build(rails=...)`, built once in
    numpy, outside any trace (call it before tracing; a table built inside one would be a
    constant of the program).

    **Arguments:** rails: "default" (the default turnout's through route as built,
    `railjax.track._turnout_sections.default_turnout_sections`, on the track
    `Turnout.default(as_built=True)`), "uk_crossing" (the S&C benchmark's crossing in its own x
    frame, `uk_crossing_rails`), a folder in the S&C layout or a `.slcs` file (`rails_from_path`,
    the sections' x the track's), a mapping of `SectionRail`s (`RAIL_KEYS`), a
    `TurnoutSections`, or a built `SectionPatchTable` (checked against the vehicle's wheel
    radius and contact half distance); vehicle: the `railjax.Vehicle` (its r0 and b);
    track: checked against "default": the synthetic crossing dip of `Turnout.default()` would
    add a second dip to the sections' own (the as-built track has none).
    Every table built here has the patches searched in each station's plane (`along_x=False`;
    tests/test_sections.py: some um from the search along x, at 1/17 of its cost); build one with
    `SectionPatchTable.build(..., along_x=True)` and pass it for the search along x. The named
    rails' tables are cached per (r0, b, precision): the default's build takes some 40 s on one
    core (152 stations of its 158 not plain, 9 x 211 (phi, d) nodes), 389 MB (values and slopes)."""
    import jax

    from ..track._track import DEFAULT_TURNOUT_NAME
    from ..track._turnout_sections import TurnoutSections
    from .._errors import is_concrete

    if isinstance(rails, SectionPatchTable):
        return build_sections_contact(rails, vehicle).patches
    geometry = (NOMINAL_RADIUS, HALF_CONTACT_DISTANCE) if vehicle is None else (float(np.asarray(vehicle.wheel_radius)),
                                                    float(np.asarray(vehicle.contact_half_distance)))
    x64 = bool(jax.config.jax_enable_x64)
    if isinstance(rails, str) and rails in RAILS_NAMES:
        if rails == "default" and track is not None and track.name == DEFAULT_TURNOUT_NAME and is_concrete(track.vertical_right):
            if float(np.abs(np.asarray(track.vertical_right)).max()) > 0.0:
                raise ValueError("rails = 'default' is not allowed on Turnout.default(), whose synthetic crossing dip "
                                 f"({DEFAULT_TURNOUT_NAME!r}, vertical_right down to "
                                 f"{float(np.asarray(track.vertical_right).min()) * 1e3:.2f} mm) would add a second dip to "
                                 "the sections' own; use Turnout.default(as_built=True)")
        with jax.ensure_compile_time_eval():
            return _named_table(rails, *geometry, x64)
    if isinstance(rails, (str, Path)):
        mapping = rails_from_path(rails)
    elif isinstance(rails, TurnoutSections):
        mapping = _turnout_mapping(rails)
    elif hasattr(rails, "keys"):
        mapping = rails
    else:
        raise TypeError(f"rails must be one of {RAILS_NAMES}, a folder or .slcs path, a mapping with keys {RAIL_KEYS}, "
                        f"a TurnoutSections or a SectionPatchTable, got {type(rails).__name__}")
    with jax.ensure_compile_time_eval():
        return build_sections_contact(mapping, vehicle, along_x=False).patches


def _turnout_mapping(built) -> dict:
    return {"left": built.left, "right": built.right, "check_left": built.left_check}


@functools.cache
def _named_table(name: str, radius: float, half_distance: float, x64: bool) -> SectionPatchTable:
    geometry = {"radius": radius, "half_distance": half_distance}
    if name == "default":
        from ..track._turnout_sections import default_turnout_sections

        built = default_turnout_sections()
        m = _turnout_mapping(built)
        return SectionPatchTable.build(m["left"], m["right"], check_left=m["check_left"], along_x=False, **geometry)
    m = uk_crossing_rails()
    return SectionPatchTable.build(m["left"], m["right"], check_left=m.get("check_left"), along_x=False, **geometry)
