"""The cube of cube2d.py with a rectangular body: a worked model edit.

Width W along the body's x axis and height H along its y axis instead of
one side L (README, "Edit the model"). Lying on face AB the centre is H/2
above the ground; the upright on corner A is theta* = atan(W / H), and
rolling over corner A lands on face AD, of length H, so the body only
repeats itself after two faces.
"""

import casadi as ca

from mechgen import MechanicalSystem, Param

PARAMS = [
    Param("m_c", 0.5, "mass of the body [kg]"),
    Param("m_w", 0.5, "mass of the wheel [kg]"),
    Param("I_c", 0.5, "inertia of the body about its centre [kg m^2]"),
    Param("I_w", 0.5, "inertia of the wheel about its centre [kg m^2]"),
    Param("b_c", 0.5, "viscous damping of the body's rotation [N m s]", lower_inclusive=True),
    Param("b_w", 0.5, "viscous damping of the wheel bearing, on the relative rate [N m s]",
          lower_inclusive=True),
    Param("g", 9.81, "gravity [m/s^2]", lower_inclusive=True),
    Param("W", 1.0, "width of the body, along its x axis (face AB) [m]"),
    Param("H", 0.6, "height of the body, along its y axis (face AD) [m]"),
    Param("mu", 0.1, "ground friction coefficient [-]", lower_inclusive=True),
]

CORNERS = {  # body coordinates in units of (W/2, H/2), counter-clockwise from A
    "A": (-1, -1),
    "B": (1, -1),
    "C": (1, 1),
    "D": (-1, 1),
}


def build():
    body = MechanicalSystem(
        name="cube2d_rect",
        coordinate_names=["x", "y", "theta", "alpha"],
        angles=["theta", "alpha"],
        input_names=["u"],
        params=PARAMS,
    )
    P = body.param
    m = P("m_c") + P("m_w")
    x, y, theta, alpha = (body.coordinate(n) for n in ("x", "y", "theta", "alpha"))
    xd, yd, thetad, alphad = (body.velocity(n) for n in ("x", "y", "theta", "alpha"))
    body.set_energies(
        kinetic=0.5 * m * (xd**2 + yd**2)
        + 0.5 * P("I_c") * thetad**2
        + 0.5 * P("I_w") * (thetad + alphad) ** 2,
        potential=m * P("g") * y,
    )
    body.add_rayleigh_dissipation(0.5 * P("b_c") * thetad**2 + 0.5 * P("b_w") * alphad**2)
    body.actuate("u", alpha)

    half = ca.vertcat(P("W") / 2, P("H") / 2)
    rotation = ca.vertcat(ca.horzcat(ca.cos(theta), -ca.sin(theta)),
                          ca.horzcat(ca.sin(theta), ca.cos(theta)))
    centre = ca.vertcat(x, y)
    corners = [centre + ca.mtimes(rotation, ca.vertcat(bx * half[0], by * half[1])) for bx, by in CORNERS.values()]
    for name, corner in zip(CORNERS, corners):
        body.add_contact(name, corner)
    body.set_friction("mu")
    body.draw_polygon("body", corners)
    body.draw_circle("wheel", centre, 0.3 * ca.fmin(P("W"), P("H")), theta + alpha)
    return body
