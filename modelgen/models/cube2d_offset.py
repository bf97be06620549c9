"""The cube of cube2d.py with its wheel off-centre: a worked model edit.

The wheel's centre sits at (0, e) in body coordinates instead of at the
body's centre (README, "Edit the model"). Everything else is cube2d: a
square body of side L, the motor between body and wheel, four corners.
With the wheel off-centre the mass matrix depends on theta and the upright
on corner A is no longer theta = pi/4: it is where the centre of mass of
body and wheel stands above A, theta* = atan(a / (a + m_w e / m)).
"""

import casadi as ca

from mechgen import MechanicalSystem, Param

PARAMS = [
    Param("m_c", 0.5, "mass of the cube body [kg]"),
    Param("m_w", 0.5, "mass of the wheel [kg]"),
    Param("I_c", 0.5, "inertia of the cube body about its centre [kg m^2]"),
    Param("I_w", 0.5, "inertia of the wheel about its centre [kg m^2]"),
    Param("b_c", 0.5, "viscous damping of the cube's rotation [N m s]", lower_inclusive=True),
    Param("b_w", 0.5, "viscous damping of the wheel bearing, on the relative rate [N m s]",
          lower_inclusive=True),
    Param("g", 9.81, "gravity [m/s^2]", lower_inclusive=True),
    Param("L", 1.0, "side length [m]"),
    Param("mu", 0.1, "ground friction coefficient [-]", lower_inclusive=True),
    Param("e", 0.1, "offset of the wheel's centre along the body's y axis [m]", lower=float("-inf")),
]

CORNERS = {  # body coordinates in units of a = L/2, counter-clockwise from A
    "A": (-1, -1),
    "B": (1, -1),
    "C": (1, 1),
    "D": (-1, 1),
}


def build():
    cube = MechanicalSystem(
        name="cube2d_offset",
        coordinate_names=["x", "y", "theta", "alpha"],
        angles=["theta", "alpha"],
        input_names=["u"],
        params=PARAMS,
    )
    P = cube.param
    x, y, theta, alpha = (cube.coordinate(n) for n in ("x", "y", "theta", "alpha"))
    xd, yd, thetad, alphad = (cube.velocity(n) for n in ("x", "y", "theta", "alpha"))
    rotation = ca.vertcat(ca.horzcat(ca.cos(theta), -ca.sin(theta)),
                          ca.horzcat(ca.sin(theta), ca.cos(theta)))
    centre = ca.vertcat(x, y)

    # The edit: the wheel's centre is a point of the body, not the centre.
    wheel = centre + ca.mtimes(rotation, ca.vertcat(0, P("e")))
    wheel_velocity = ca.jtimes(wheel, cube.q, cube.v)
    cube.set_energies(
        kinetic=0.5 * P("m_c") * (xd**2 + yd**2)
        + 0.5 * P("I_c") * thetad**2
        + 0.5 * P("m_w") * ca.sumsqr(wheel_velocity)
        + 0.5 * P("I_w") * (thetad + alphad) ** 2,
        potential=P("g") * (P("m_c") * y + P("m_w") * wheel[1]),
    )
    cube.add_rayleigh_dissipation(0.5 * P("b_c") * thetad**2 + 0.5 * P("b_w") * alphad**2)
    cube.actuate("u", alpha)

    a = P("L") / 2
    corners = [centre + ca.mtimes(rotation, ca.vertcat(bx * a, by * a)) for bx, by in CORNERS.values()]
    for name, corner in zip(CORNERS, corners):
        cube.add_contact(name, corner)
    cube.set_friction("mu")
    cube.draw_polygon("body", corners)
    cube.draw_circle("wheel", wheel, 0.3 * P("L"), theta + alpha)
    return cube
