"""A planar one-legged hopper: the monopod of the contact-implicit MPC
literature (Raibert's hopper, as in Le Cleac'h, Howell et al., "Fast
Contact-Implicit Model Predictive Control", T-RO 2024), stated as physics.

A body (position x, z of its hip, pitch phi) carries a leg on a hip joint
(angle psi relative to the body) whose prismatic joint sets its length l;
the foot at the end of the leg is the one contact. Two actuators: a hip
torque between body and leg, and a leg force along the leg. The leg's
upper part turns with the leg (inertia I_l about the hip), its lower part
and the foot are a point mass m_f at the foot. Parameters follow that
paper's hopper (body 3 kg, 0.75 kg m^2; leg 0.3 kg; friction 0.8); the
foot mass and the small joint damping are this model's choice.
"""

import casadi as ca

from mechgen import MechanicalSystem, Param

PARAMS = [
    Param("m_b", 3.0, "mass of the body, at the hip [kg]"),
    Param("I_b", 0.75, "inertia of the body about the hip [kg m^2]"),
    Param("m_f", 0.3, "mass of the lower leg and foot, at the foot [kg]"),
    Param("I_l", 0.075, "inertia of the upper leg about the hip [kg m^2]"),
    Param("b_h", 0.1, "viscous damping of the hip joint [N m s]", lower_inclusive=True),
    Param("b_l", 1.0, "viscous damping of the leg's prismatic joint [N s/m]", lower_inclusive=True),
    Param("g", 9.81, "gravity [m/s^2]", lower_inclusive=True),
    Param("l0", 0.5, "leg length the hopper stands at [m]"),
    Param("mu", 0.8, "ground friction coefficient [-]", lower_inclusive=True),
]


def build():
    hopper = MechanicalSystem(
        name="hopper2d",
        coordinate_names=["x", "z", "phi", "psi", "l"],
        angles=["phi", "psi"],
        input_names=["tau_hip", "f_leg"],
        params=PARAMS,
    )
    P = hopper.param
    x, z, phi, psi, l = (hopper.coordinate(n) for n in ("x", "z", "phi", "psi", "l"))
    xd, zd, phid, psid, ld = (hopper.velocity(n) for n in ("x", "z", "phi", "psi", "l"))

    hip = ca.vertcat(x, z)
    leg_angle = phi + psi  # the leg's absolute angle from the downward vertical
    along_leg = ca.vertcat(ca.sin(leg_angle), -ca.cos(leg_angle))
    foot = hip + l * along_leg
    foot_velocity = ca.jtimes(foot, hopper.q, hopper.v)

    hopper.set_energies(
        kinetic=0.5 * P("m_b") * (xd**2 + zd**2)
        + 0.5 * P("I_b") * phid**2
        + 0.5 * P("I_l") * (phid + psid) ** 2
        + 0.5 * P("m_f") * ca.sumsqr(foot_velocity),
        potential=P("g") * (P("m_b") * z + P("m_f") * foot[1]),
    )
    hopper.add_rayleigh_dissipation(0.5 * P("b_h") * psid**2 + 0.5 * P("b_l") * ld**2)
    # The hip motor acts between body and leg, the leg actuator along the leg.
    hopper.actuate("tau_hip", psi)
    hopper.actuate("f_leg", l)

    hopper.add_contact("foot", foot)
    hopper.set_friction("mu")

    # What `cube plot` and `cube animate` draw: the body as a box about the
    # hip, the leg, and the foot.
    rotation = ca.vertcat(ca.horzcat(ca.cos(phi), -ca.sin(phi)), ca.horzcat(ca.sin(phi), ca.cos(phi)))
    box = [hip + ca.mtimes(rotation, ca.vertcat(bx, bz)) for bx, bz in ((-0.2, 0.0), (0.2, 0.0), (0.2, 0.15), (-0.2, 0.15))]
    hopper.draw_polygon("body", box)
    hopper.draw_line("leg", hip, foot)
    hopper.draw_circle("foot", foot, 0.03, leg_angle)
    return hopper
