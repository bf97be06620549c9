"""Planar rigid-body systems described as physics: energies, forces, contact points.

A model states its generalized coordinates, kinetic and potential energy,
Rayleigh dissipation, actuators (by the coordinate they do work on) and the
points that may touch the ground. Everything the solvers need (mass matrix,
Euler-Lagrange forces with Coriolis terms, gaps, contact Jacobians,
integrators) is derived here, symbolically, never typed in by hand.
"""

from dataclasses import dataclass, field

import casadi as ca


@dataclass
class Param:
    """A physical parameter that stays a runtime input of the generated code."""

    name: str
    default: float
    doc: str
    # Allowed range, checked by the generated Rust `Params::validate`.
    lower: float = 0.0
    lower_inclusive: bool = False
    upper: float = float("inf")


@dataclass
class ContactPoint:
    name: str
    position: ca.SX  # world position (2x1) as a function of q and p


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
    q: ca.SX = field(init=False)
    v: ca.SX = field(init=False)
    u: ca.SX = field(init=False)
    p: ca.SX = field(init=False)
    kinetic: ca.SX = field(init=False, default=None)
    potential: ca.SX = field(init=False, default=None)
    dissipation: ca.SX = field(init=False, default=None)
    actuated_coordinates: list = field(init=False, default_factory=list)
    contacts: list = field(init=False, default_factory=list)
    friction_coefficient: ca.SX = field(init=False, default=None)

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
        raise KeyError(name)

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

    def add_contact(self, name, position):
        self.contacts.append(ContactPoint(name, position))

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
                raise ValueError(f"input {self.input_names[k]} acts on no coordinate")
            tau = tau + ca.gradient(coord, self.q) * self.u[k]
        return tau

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
