"""A triangle with a reaction wheel: an equilateral body of side L with a
flywheel at its centroid, the motor torque u between wheel and body, and a
contact at each corner, named A, B, C counter-clockwise. Lying on face AB,
it can tip onto corner A, or roll over A onto face CA.
"""

import math

import casadi as ca

from mechgen import MechanicalSystem, Param

PARAMS = [
    Param("m_c", 0.5, "mass of the triangular body [kg]"),
    Param("m_w", 0.5, "mass of the wheel [kg]"),
    Param("I_c", 0.3, "inertia of the body about its centroid [kg m^2]"),
    Param("I_w", 0.3, "inertia of the wheel about its centre [kg m^2]"),
    Param("b_c", 0.5, "viscous damping of the body's rotation [N m s]", lower_inclusive=True),
    Param("b_w", 0.5, "viscous damping of the wheel bearing, on the relative rate [N m s]", lower_inclusive=True),
    Param("g", 9.81, "gravity [m/s^2]", lower_inclusive=True),
    Param("L", 1.0, "side length [m]"),
    Param("mu", 0.3, "ground friction coefficient [-]", lower_inclusive=True),
]


def build():
    tri = MechanicalSystem(name="tribot", coordinate_names=["x", "y", "theta", "alpha"], angles=["theta", "alpha"], input_names=["u"], params=PARAMS)
    P = tri.param
    m = P("m_c") + P("m_w")
    x, y, theta, alpha = (tri.coordinate(n) for n in ("x", "y", "theta", "alpha"))
    xd, yd, thetad, alphad = (tri.velocity(n) for n in ("x", "y", "theta", "alpha"))
    tri.set_energies(
        kinetic=0.5 * m * (xd**2 + yd**2) + 0.5 * P("I_c") * thetad**2 + 0.5 * P("I_w") * (thetad + alphad) ** 2,
        potential=m * P("g") * y,
    )
    tri.add_rayleigh_dissipation(0.5 * P("b_c") * thetad**2 + 0.5 * P("b_w") * alphad**2)
    tri.actuate("u", alpha)

    # Corners about the centroid: the base AB below it by a third of the height.
    side = P("L")
    height = side * math.sqrt(3) / 2
    corners_body = {"A": (-side / 2, -height / 3), "B": (side / 2, -height / 3), "C": (0, 2 * height / 3)}
    rotation = ca.vertcat(ca.horzcat(ca.cos(theta), -ca.sin(theta)), ca.horzcat(ca.sin(theta), ca.cos(theta)))
    centre = ca.vertcat(x, y)
    corners = [centre + ca.mtimes(rotation, ca.vertcat(bx, by)) for bx, by in corners_body.values()]
    for name, corner in zip(corners_body, corners):
        tri.add_contact(name, corner)
    tri.set_friction("mu")

    tri.draw_polygon("body", corners)
    tri.draw_circle("wheel", centre, 0.15 * P("L"), theta + alpha)
    return tri
