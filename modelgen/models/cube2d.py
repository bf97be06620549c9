"""The inertia-wheel cube in the plane (shared/FORMULATION.md, section 1).

A square body of side L with a flywheel at its centre; the motor torque u
acts between wheel and body. The model is stated as physics; mechgen
derives the mass matrix, the Euler-Lagrange forces and the contact terms.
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
]

CORNERS = {  # body coordinates in units of a = L/2, counter-clockwise from A
    "A": (-1, -1),
    "B": (1, -1),
    "C": (1, 1),
    "D": (-1, 1),
}


def build():
    cube = MechanicalSystem(
        name="cube2d",
        coordinate_names=["x", "y", "theta", "alpha"],
        angles=["theta", "alpha"],
        input_names=["u"],
        params=PARAMS,
    )
    P = cube.param
    m = P("m_c") + P("m_w")
    x, y, theta, alpha = (cube.coordinate(n) for n in ("x", "y", "theta", "alpha"))
    xd, yd, thetad, alphad = (cube.velocity(n) for n in ("x", "y", "theta", "alpha"))

    # alpha is the wheel's angle relative to the body, so the wheel's absolute
    # rate is thetad + alphad.
    cube.set_energies(
        kinetic=0.5 * m * (xd**2 + yd**2)
        + 0.5 * P("I_c") * thetad**2
        + 0.5 * P("I_w") * (thetad + alphad) ** 2,
        potential=m * P("g") * y,
    )
    cube.add_rayleigh_dissipation(0.5 * P("b_c") * thetad**2 + 0.5 * P("b_w") * alphad**2)
    # The motor sits between body and wheel: it does work on the relative angle.
    cube.actuate("u", alpha)

    a = P("L") / 2
    rotation = ca.vertcat(ca.horzcat(ca.cos(theta), -ca.sin(theta)),
                          ca.horzcat(ca.sin(theta), ca.cos(theta)))
    centre = ca.vertcat(x, y)
    corners = [centre + ca.mtimes(rotation, ca.vertcat(bx * a, by * a)) for bx, by in CORNERS.values()]
    for name, corner in zip(CORNERS, corners):
        cube.add_contact(name, corner)
    cube.set_friction("mu")

    # What `cube plot` and `cube animate` draw: the outline and the wheel,
    # with a spoke at the wheel's absolute angle.
    cube.draw_polygon("body", corners)
    cube.draw_circle("wheel", centre, 0.3 * P("L"), theta + alpha)
    return cube
