"""A regular hexagon with a reaction wheel at its centre: a model file for
`cube new` (`cube new ../hexbot --model examples/models/hexbot.py --like
cube2d`). Contacts A..F counter-clockwise, face AB on the ground at theta =
0, so the cube family's problems (swing-up onto corner A) and its corner
balance apply.
"""

import math

import casadi as ca

from mechgen import MechanicalSystem, Param

PARAMS = [
    Param("m_c", 0.5, "mass of the hexagonal body [kg]"),
    Param("m_w", 0.5, "mass of the wheel [kg]"),
    Param("I_c", 0.4, "inertia of the body about its centre [kg m^2]"),
    Param("I_w", 0.4, "inertia of the wheel about its centre [kg m^2]"),
    Param("b_c", 0.5, "viscous damping of the body's rotation [N m s]", lower_inclusive=True),
    Param("b_w", 0.5, "viscous damping of the wheel bearing, on the relative rate [N m s]", lower_inclusive=True),
    Param("g", 9.81, "gravity [m/s^2]", lower_inclusive=True),
    Param("L", 0.6, "side length (= circumradius) [m]"),
    Param("mu", 0.2, "ground friction coefficient [-]", lower_inclusive=True),
]

NAMES = ["A", "B", "C", "D", "E", "F"]


def build():
    hexa = MechanicalSystem(name="hexbot", coordinate_names=["x", "y", "theta", "alpha"], angles=["theta", "alpha"], input_names=["u"], params=PARAMS)
    P = hexa.param
    m = P("m_c") + P("m_w")
    x, y, theta, alpha = (hexa.coordinate(n) for n in ("x", "y", "theta", "alpha"))
    xd, yd, thetad, alphad = (hexa.velocity(n) for n in ("x", "y", "theta", "alpha"))
    hexa.set_energies(
        kinetic=0.5 * m * (xd**2 + yd**2) + 0.5 * P("I_c") * thetad**2 + 0.5 * P("I_w") * (thetad + alphad) ** 2,
        potential=m * P("g") * y,
    )
    hexa.add_rayleigh_dissipation(0.5 * P("b_c") * thetad**2 + 0.5 * P("b_w") * alphad**2)
    hexa.actuate("u", alpha)
    rotation = ca.vertcat(ca.horzcat(ca.cos(theta), -ca.sin(theta)), ca.horzcat(ca.sin(theta), ca.cos(theta)))
    centre = ca.vertcat(x, y)
    # Vertices at -120, -60, 0, 60, 120, 180 degrees: face AB at the bottom.
    corners = []
    for k, name in enumerate(NAMES):
        angle = math.radians(-120 + 60 * k)
        corner = centre + ca.mtimes(rotation, ca.vertcat(P("L") * math.cos(angle), P("L") * math.sin(angle)))
        hexa.add_contact(name, corner)
        corners.append(corner)
    hexa.set_friction("mu")
    hexa.draw_polygon("body", corners)
    hexa.draw_circle("wheel", centre, 0.3 * P("L"), theta + alpha)
    return hexa
