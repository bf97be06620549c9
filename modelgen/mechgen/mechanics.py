"""Planar rigid-body systems described as physics: energies, forces, contact points.

A model states its generalized coordinates, kinetic and potential energy,
Rayleigh dissipation, actuators (by the coordinate they do work on) and the
points that may touch the ground. Everything the solvers need (mass matrix,
Euler-Lagrange forces with Coriolis terms, gaps, contact Jacobians,
integrators) is derived here, symbolically, never typed in by hand.
"""

import keyword
import math
import re
from dataclasses import dataclass, field

import casadi as ca


class ModelError(ValueError):
    """A model declaration that breaks a rule; the message names the model
    file, the declaration and the rule."""


# Names become Rust fields, CSV columns and C-visible strings: they must be
# identifiers in all three and no keyword of any (README, "Add your own model").
RUST_KEYWORDS = set("""as async await break const continue crate dyn else enum extern false fn for if impl in let loop
match mod move mut pub ref return self Self static struct super trait true type unsafe use where while abstract become box
do final gen macro override priv try typeof unsized virtual yield""".split())
C_KEYWORDS = set("""auto break case char const continue default do double else enum extern float for goto if inline int
long register restrict return short signed sizeof static struct switch typedef union unsigned void volatile while bool
true false _Alignas _Alignof _Atomic _Bool _Complex _Generic _Imaginary _Noreturn _Static_assert _Thread_local""".split())
IDENTIFIER = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")


def check_name(kind, name):
    """The reason `name` cannot be used, or None."""
    if not isinstance(name, str) or not IDENTIFIER.match(name):
        return f"{kind} name {name!r} is not an identifier (letters, digits and _, not starting with a digit)"
    if name in RUST_KEYWORDS or name in C_KEYWORDS or keyword.iskeyword(name):
        return f"{kind} name {name!r} is a keyword of Rust, C or Python; choose another name (e.g. {name}_)"
    if name.startswith("__"):
        return f"{kind} name {name!r} starts with two underscores (reserved in C and Rust)"
    return None


@dataclass
class Param:
    """A physical parameter that stays a runtime input of the generated code."""

    name: str
    default: float
    doc: str
    # Allowed range, checked by the generated Rust `Params::validate`:
    # numbers or +-inf, lower <= upper.
    lower: float = 0.0
    lower_inclusive: bool = False
    upper: float = float("inf")

    def problems(self):
        """The rules this declaration breaks, as messages."""
        out = []
        bad = check_name("parameter", self.name)
        if bad:
            return [bad]
        def number(v):
            return isinstance(v, (int, float)) and not isinstance(v, bool) and not math.isnan(v)
        for what in ("default", "lower", "upper"):
            v = getattr(self, what)
            if not number(v):
                out.append(f"parameter {self.name!r}: {what} = {v!r} is not a number")
        if out:
            return out
        if not math.isfinite(self.default):
            out.append(f"parameter {self.name!r}: default {self.default} is not finite")
        if self.lower > self.upper:
            out.append(f"parameter {self.name!r}: lower bound {self.lower} is above the upper bound {self.upper}")
        elif self.lower == self.upper and not self.lower_inclusive:
            out.append(f"parameter {self.name!r}: the range ({self.lower}, {self.upper}] is empty")
        below = self.default < self.lower or (self.default == self.lower and not self.lower_inclusive)
        if math.isfinite(self.default) and (below or self.default > self.upper):
            opening = "[" if self.lower_inclusive else "("
            out.append(f"parameter {self.name!r}: default {self.default} is outside its range "
                       f"{opening}{self.lower}, {self.upper}]")
        return out


@dataclass
class Brake:
    """An input that is a brake on a joint, not a motor: it does work on
    `coordinate` like an actuator, but only ever against the joint's rate
    (u * d(coordinate)/dt <= 0), with a capacity |u| <= the parameter
    `capacity`. Trajectory optimization treats the input as the brake's
    torque; the simulator as the commanded capacity of a Coulomb-like
    friction on the joint (stick or slip, decided by complementarity)."""

    input: str
    coordinate: ca.SX
    capacity: str


@dataclass
class ContactPoint:
    name: str
    position: ca.SX  # world position (2x1) as a function of q and p


@dataclass
class Shape:
    """Something to draw, in world coordinates as a function of q and p.

    kind "polygon": a closed outline through `points`; "line": a segment
    from points[0] to points[1]; "circle": centre points[0], `radius`, and a
    spoke at world angle `angle` (so a spinning wheel shows)."""

    name: str
    kind: str
    points: list
    radius: ca.SX = None
    angle: ca.SX = None

    def values(self):
        out = [c for p in self.points for c in (p[0], p[1])]
        if self.kind == "circle":
            out += [self.radius, self.angle]
        return out


@dataclass
class MechanicalSystem:
    """A planar mechanical system with point contacts against the ground y = 0.

    Ground contact forces are resolved in the ground frame, per point
    (tangential along +x, normal along +y), because a friction cone is only
    meaningful there.
    """

    name: str
    coordinate_names: list
    input_names: list
    params: list
    # The coordinates that are angles: a pose and the same pose with such a
    # coordinate 2 pi further are one; the C API's controllers refuse an
    # angle measured more than pi from its resting value (unwrapped).
    angles: list = field(default_factory=list)
    q: ca.SX = field(init=False)
    v: ca.SX = field(init=False)
    u: ca.SX = field(init=False)
    p: ca.SX = field(init=False)
    kinetic: ca.SX = field(init=False, default=None)
    potential: ca.SX = field(init=False, default=None)
    dissipation: ca.SX = field(init=False, default=None)
    actuated_coordinates: list = field(init=False, default_factory=list)
    brakes: list = field(init=False, default_factory=list)
    contacts: list = field(init=False, default_factory=list)
    friction_coefficient: ca.SX = field(init=False, default=None)
    shapes: list = field(init=False, default_factory=list)

    def __post_init__(self):
        nq = len(self.coordinate_names)
        self.q = ca.SX.sym("q", nq)
        self.v = ca.SX.sym("v", nq)
        self.u = ca.SX.sym("u", len(self.input_names))
        self.p = ca.SX.sym("p", len(self.params))
        self.dissipation = ca.SX(0)
        self.actuated_coordinates = [None] * len(self.input_names)

    # -- description -----------------------------------------------------

    def param(self, name):
        for i, prm in enumerate(self.params):
            if prm.name == name:
                return self.p[i]
        raise ModelError(f"model {self.name}: no parameter named {name!r} "
                         f"(declared: {', '.join(p.name for p in self.params)})")

    def coordinate(self, name):
        return self.q[self.coordinate_names.index(name)]

    def velocity(self, name):
        return self.v[self.coordinate_names.index(name)]

    def set_energies(self, kinetic, potential):
        self.kinetic = kinetic
        self.potential = potential

    def add_rayleigh_dissipation(self, d):
        """D(q, v) with generalized damping force -dD/dv."""
        self.dissipation = self.dissipation + d

    def actuate(self, input_name, work_coordinate):
        """The input does work on `work_coordinate(q)`: Q = (d work_coordinate / dq)^T u."""
        self.actuated_coordinates[self.input_names.index(input_name)] = work_coordinate

    def add_brake(self, input_name, work_coordinate, capacity_param):
        """The input is a brake on `work_coordinate(q)` (see `Brake`): it acts
        like `actuate`, and the generated `brake_power` rows keep it
        dissipative."""
        self.actuate(input_name, work_coordinate)
        self.brakes.append(Brake(input_name, work_coordinate, capacity_param))

    def add_contact(self, name, position):
        self.contacts.append(ContactPoint(name, position))

    def set_friction(self, param_name):
        """The ground friction coefficient: one of the declared parameters."""
        self.friction_coefficient = self.param(param_name)

    def draw_polygon(self, name, points):
        """A closed outline through `points` (world positions, functions of q)."""
        self.shapes.append(Shape(name, "polygon", list(points)))

    def draw_line(self, name, start, end):
        self.shapes.append(Shape(name, "line", [start, end]))

    def draw_circle(self, name, centre, radius, angle):
        """A circle with a spoke at world angle `angle` (e.g. a wheel's)."""
        self.shapes.append(Shape(name, "circle", [centre], radius=radius, angle=angle))

    # -- validation ------------------------------------------------------

    def validate(self, source):
        """Check every declaration; raise ModelError naming `source` (the
        model file), the declaration and the rule it breaks."""
        problems = []
        bad = check_name("model", self.name)
        if bad:
            problems.append(bad)
        for kind, names in (("coordinate", self.coordinate_names), ("input", self.input_names),
                            ("contact", [c.name for c in self.contacts]), ("shape", [s.name for s in self.shapes])):
            for n in names:
                bad = check_name(kind, n)
                if bad:
                    problems.append(bad)
            dupes = sorted({n for n in names if names.count(n) > 1})
            if dupes:
                problems.append(f"{kind} names must be unique: {', '.join(map(str, dupes))} appear more than once")
        for a in self.angles:
            if a not in self.coordinate_names:
                problems.append(f"angle {a!r} is not a coordinate; the coordinates are {', '.join(self.coordinate_names)}")
        dupes = sorted({a for a in self.angles if list(self.angles).count(a) > 1})
        if dupes:
            problems.append(f"angles must be unique: {', '.join(map(str, dupes))} appear more than once")
        for prm in self.params:
            problems.extend(prm.problems())
        param_names = [p.name for p in self.params]
        dupes = sorted({n for n in param_names if param_names.count(n) > 1})
        if dupes:
            problems.append(f"parameter names must be unique: {', '.join(dupes)} appear more than once")
        if not problems:
            # Every name is a column of trajectory.csv: they must not collide.
            columns = ["t"] + self.state_names() + list(self.input_names) + self.force_names() + self.slack_names()
            clash = sorted({c for c in columns if columns.count(c) > 1})
            if clash:
                problems.append(f"the names {', '.join(clash)} appear twice among the CSV columns "
                                f"(t, states, velocities as NAMEd, inputs, forces lt_/ln_CONTACT, slacks)")
        if self.kinetic is None or self.potential is None:
            problems.append("no energies: call set_energies(kinetic=..., potential=...)")
        for k, coord in enumerate(self.actuated_coordinates):
            name = self.input_names[k]
            if coord is None:
                problems.append(f"input {name!r} acts on no coordinate: call actuate({name!r}, coordinate)")
            elif not self._only_q_and_p(coord):
                problems.append(f"input {name!r}: the coordinate it works on must depend on q only")
            elif not ca.depends_on(coord, self.q):
                problems.append(f"input {name!r}: the coordinate it works on does not depend on q")
        for brk in self.brakes:
            if brk.input not in self.input_names:
                problems.append(f"brake {brk.input!r} is not a declared input")
            if brk.capacity not in [p.name for p in self.params]:
                problems.append(f"brake {brk.input!r}: its capacity {brk.capacity!r} is not a declared parameter")
        if len({b.input for b in self.brakes}) != len(self.brakes):
            problems.append("an input is declared a brake twice")
        if self.brakes and len(self.brakes) == len(self.input_names):
            problems.append("every input is a brake: a model needs at least one motor")
        if not self.contacts:
            problems.append("no contact points: add_contact(name, position) at least once")
        for c in self.contacts:
            if c.position.shape != (2, 1):
                problems.append(f"contact {c.name!r}: the position must be a 2x1 (x, y) expression")
            elif not self._only_q_and_p(c.position):
                problems.append(f"contact {c.name!r}: the position must depend on q (and parameters) only")
        mu = self.friction_coefficient
        if mu is None:
            problems.append("no friction coefficient: call set_friction(PARAMETER_NAME)")
        elif not (mu.is_symbolic() and any(ca.is_equal(mu, self.p[i]) for i in range(self.p.numel()))):
            problems.append("the friction coefficient must be one declared parameter (set_friction(NAME))")
        for shp in self.shapes:
            if shp.kind not in ("polygon", "line", "circle"):
                problems.append(f"shape {shp.name!r}: unknown kind {shp.kind!r}")
                continue
            if shp.kind == "polygon" and len(shp.points) < 3:
                problems.append(f"shape {shp.name!r}: a polygon needs at least 3 points")
            for v in shp.values():
                if ca.SX(v).numel() != 1 or not self._only_q_and_p(ca.SX(v)):
                    problems.append(f"shape {shp.name!r}: its points must be 2x1 and depend on q only")
                    break
        if problems:
            raise ModelError(f"{source}: model {self.name!r}:\n  - " + "\n  - ".join(problems))

    def _only_q_and_p(self, expr):
        allowed = {self.q[i].name() for i in range(self.q.numel())} | {self.p[i].name() for i in range(self.p.numel())}
        return all(s.name() in allowed and any(ca.is_equal(s, t) for t in self._q_and_p()) for s in ca.symvar(ca.SX(expr)))

    def _q_and_p(self):
        return [self.q[i] for i in range(self.q.numel())] + [self.p[i] for i in range(self.p.numel())]

    def friction_param(self):
        for i, prm in enumerate(self.params):
            if ca.is_equal(self.friction_coefficient, self.p[i]):
                return prm.name
        raise ModelError("the friction coefficient is not a declared parameter")

    # -- names -----------------------------------------------------------

    def state_names(self):
        return list(self.coordinate_names) + [n + "d" for n in self.coordinate_names]

    def force_names(self):
        return [f"{k}_{c.name}" for c in self.contacts for k in ("lt", "ln")]

    def slack_names(self):
        return [f"{k}_{c.name}" for k in ("lp", "lm", "gamma") for c in self.contacts]

    def shape_values(self):
        """The drawing's values, stacked, and their layout for the manifest."""
        values, layout = [], []
        for shp in self.shapes:
            vals = shp.values()
            layout.append({"name": shp.name, "kind": shp.kind, "points": len(shp.points), "offset": len(values)})
            values += vals
        return values, layout

    # -- derived quantities ----------------------------------------------

    @property
    def nq(self):
        return self.q.numel()

    @property
    def nx(self):
        return 2 * self.nq

    @property
    def nu(self):
        return self.u.numel()

    @property
    def nforce(self):
        return 2 * len(self.contacts)

    def mass_matrix(self):
        return ca.hessian(self.kinetic, self.v)[0]

    def generalized_force(self):
        """Everything but contact: Q_nc + dT/dq - dV/dq - (d/dq dT/dv) v.

        The last term is the Coriolis/centrifugal part of d/dt(dT/dv); it is
        kept in general even where it vanishes (the cube's mass matrix is
        constant)."""
        momentum = ca.gradient(self.kinetic, self.v)
        coriolis = ca.mtimes(ca.jacobian(momentum, self.q), self.v)
        tau = (
            ca.gradient(self.kinetic, self.q)
            - ca.gradient(self.potential, self.q)
            - coriolis
            - ca.gradient(self.dissipation, self.v)
        )
        for k, coord in enumerate(self.actuated_coordinates):
            if coord is None:
                raise ModelError(f"input {self.input_names[k]} acts on no coordinate")
            tau = tau + ca.gradient(coord, self.q) * self.u[k]
        return tau

    def brake_indices(self):
        return [self.input_names.index(b.input) for b in self.brakes]

    def brake_jacobian(self):
        """d(coordinate)/dq of every brake, one row each: the joint rates
        are brake_jacobian() v."""
        if not self.brakes:
            return ca.SX(0, self.nq)
        return ca.vertcat(*[ca.jacobian(b.coordinate, self.q) for b in self.brakes])

    def contact_positions(self):
        """Stacked (x_i, y_i) of every contact point."""
        return ca.vertcat(*[c.position for c in self.contacts])

    def contact_gaps(self):
        return ca.vertcat(*[c.position[1] for c in self.contacts])

    def contact_jacobian(self):
        return ca.jacobian(self.contact_positions(), self.q)

    def contact_velocities(self):
        return ca.mtimes(self.contact_jacobian(), self.v)

    def forward_dynamics(self, lam):
        """Accelerations for contact forces `lam` = (lt_1, ln_1, lt_2, ln_2, ...)."""
        rhs = self.generalized_force() + ca.mtimes(self.contact_jacobian().T, lam)
        return ca.solve(self.mass_matrix(), rhs)

    def energy(self):
        return ca.vertcat(self.kinetic, self.potential)
