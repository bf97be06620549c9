"""The cube of cube2d.py with a brake on its wheel: the jump-up's model.

Everything of cube2d (a square body of side L, the wheel at its centre, the
motor u between body and wheel, four corners) plus a second actuator: a
brake u_b between wheel and body, on the wheel's relative angle like the
motor. The brake only ever opposes the wheel's relative rate (the
generated `brake_power` rows, u_b * alphad <= 0) and holds at most B_max.
A cube whose motor cannot tip it (u_max below (m_c + m_w) g L/2) spins the
wheel up and brakes it: the wheel's angular momentum goes into the body,
which jumps from face AB onto corner A (Cubli, Gajamohan et al. 2012).

cube2d itself stays the one-torque model of shared/FORMULATION.md: its
dimensions, CSV columns and C ABI are what other tools read.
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
    # Rubber edges, as Cubli's: a jump turns the body about A in tens of
    # milliseconds, and the ground must then push A sideways about as hard as
    # up (the centre leaves at 45 degrees), which mu = 0.1 cannot hold.
    Param("mu", 1.0, "ground friction coefficient [-]", lower_inclusive=True),
    Param("B_max", 100.0, "the brake's capacity: the most torque it holds [N m]", lower_inclusive=True),
]

CORNERS = {  # body coordinates in units of a = L/2, counter-clockwise from A
    "A": (-1, -1),
    "B": (1, -1),
    "C": (1, 1),
    "D": (-1, 1),
}


def build():
    cube = MechanicalSystem(
        name="cube2d_brake",
        coordinate_names=["x", "y", "theta", "alpha"],
        angles=["theta", "alpha"],
        input_names=["u", "u_b"],
        params=PARAMS,
    )
    P = cube.param
    m = P("m_c") + P("m_w")
    x, y, theta, alpha = (cube.coordinate(n) for n in ("x", "y", "theta", "alpha"))
    xd, yd, thetad, alphad = (cube.velocity(n) for n in ("x", "y", "theta", "alpha"))

    cube.set_energies(
        kinetic=0.5 * m * (xd**2 + yd**2)
        + 0.5 * P("I_c") * thetad**2
        + 0.5 * P("I_w") * (thetad + alphad) ** 2,
        potential=m * P("g") * y,
    )
    cube.add_rayleigh_dissipation(0.5 * P("b_c") * thetad**2 + 0.5 * P("b_w") * alphad**2)
    cube.actuate("u", alpha)
    # The edit: a brake between body and wheel, on the same relative angle.
    cube.add_brake("u_b", alpha, "B_max")

    a = P("L") / 2
    rotation = ca.vertcat(ca.horzcat(ca.cos(theta), -ca.sin(theta)),
                          ca.horzcat(ca.sin(theta), ca.cos(theta)))
    centre = ca.vertcat(x, y)
    corners = [centre + ca.mtimes(rotation, ca.vertcat(bx * a, by * a)) for bx, by in CORNERS.values()]
    for name, corner in zip(CORNERS, corners):
        cube.add_contact(name, corner)
    cube.set_friction("mu")

    cube.draw_polygon("body", corners)
    cube.draw_circle("wheel", centre, 0.3 * P("L"), theta + alpha)
    return cube
