"""Stage-wise functions of a contact-implicit transcription.

Every function here concerns one knot or one interval, so the runtime can
assemble a transcription for any number of knots from the same generated
code. Contact forces are laid out per point as (tangential, normal).
"""

import casadi as ca

from .codegen import FunctionSet


def _retarget(system, expr_fn):
    """A casadi Function of (q, v, u, lam, p) built from the system's own symbols.

    Stage functions call it on fresh input symbols, so e.g. `q` and `q_next`
    can be different inputs of one function."""
    lam = ca.SX.sym("lam", system.nforce)
    return ca.Function(
        "tmp", [system.q, system.v, system.u, lam, system.p], [expr_fn(lam)]
    )


def add_stage_functions(fs: FunctionSet, system):
    nq, nx, nu, nf = system.nq, system.nx, system.nu, system.nforce
    ncp = len(system.contacts)
    p = ca.SX.sym("p", system.p.numel())

    accel = _retarget(system, system.forward_dynamics)
    tau_fn = _retarget(system, lambda lam: system.generalized_force())
    positions = _retarget(system, lambda lam: system.contact_positions())
    gaps = _retarget(system, lambda lam: system.contact_gaps())
    mass = _retarget(system, lambda lam: system.mass_matrix())
    jac = _retarget(system, lambda lam: system.contact_jacobian())
    cvel = _retarget(system, lambda lam: system.contact_velocities())
    energy = _retarget(system, lambda lam: system.energy())
    mu = ca.Function("mu", [system.p], [system.friction_coefficient])(p)

    def sym(name, n):
        return ca.SX.sym(name, n)

    q, v, u, lam = sym("q", nq), sym("v", nq), sym("u", nu), sym("lam", nf)
    zero_u, zero_lam = ca.DM.zeros(nu), ca.DM.zeros(nf)

    # -- the model itself (simulator, MPC, tests) --------------------------
    fs.add("mass_matrix", [("q", q), ("p", p)], ("M", mass(q, v, zero_u, zero_lam, p)),
           doc="Mass matrix M(q).")
    fs.add("tau", [("q", q), ("v", v), ("u", u), ("p", p)], ("tau", tau_fn(q, v, u, zero_lam, p)),
           wrt=["q", "v", "u"],
           doc="Generalized force without contact: actuation, damping, gravity, Coriolis.")
    fs.add("contact_points", [("q", q), ("p", p)], ("points", positions(q, v, zero_u, zero_lam, p)),
           wrt=["q"], hessian=True,
           doc="World positions (x_i, y_i) of the contact points, stacked.")
    q_ref = sym("q_ref", nq)
    fs.add("contact_pin", [("q", q), ("q_ref", q_ref), ("p", p)],
           ("pin", positions(q, v, zero_u, zero_lam, p) - positions(q_ref, v, zero_u, zero_lam, p)),
           wrt=["q", "q_ref"], hessian=True,
           doc="contact_points(q) - contact_points(q_ref): a corner held where it was at q_ref.")
    fs.add("contact_gap", [("q", q), ("p", p)], ("phi", gaps(q, v, zero_u, zero_lam, p)),
           wrt=["q"], doc="Signed height of every contact point above the ground.")
    fs.add("contact_jacobian", [("q", q), ("p", p)], ("J", jac(q, v, zero_u, zero_lam, p)),
           derivative_of=("contact_points", ["q"]),
           doc="d(contact_points)/dq, rows (x_1, y_1, x_2, ...).")
    fs.add("contact_velocities", [("q", q), ("v", v), ("p", p)],
           ("points_dot", cvel(q, v, zero_u, zero_lam, p)), wrt=["q", "v"],
           doc="World velocities of the contact points, stacked.")
    fs.add("forward_dynamics", [("q", q), ("v", v), ("u", u), ("lam", lam), ("p", p)],
           ("vdot", accel(q, v, u, lam, p)), wrt=["q", "v", "u", "lam"],
           doc="Accelerations M^-1 (tau + J^T lam).")
    fs.add("energy", [("q", q), ("v", v), ("p", p)], ("energy", energy(q, v, zero_u, zero_lam, p)),
           wrt=["q", "v"], doc="Kinetic and potential energy.")

    s, s_next = sym("s", nx), sym("s_next", nx)
    h = sym("h", 1)

    def split(state):
        return state[:nq], state[nq:]

    qs, vs = split(s)
    fs.add("dynamics", [("s", s), ("u", u), ("lam", lam), ("p", p)],
           ("sdot", ca.vertcat(vs, accel(qs, vs, u, lam, p))), wrt=["s", "u", "lam"],
           doc="Continuous-time state derivative; its Jacobian is the linearization (A, B, B_lam).")

    v_plus = vs + h * accel(qs, vs, u, lam, p)
    steps = {
        "sie": ca.vertcat(qs + h * v_plus, v_plus),
        "ee": ca.vertcat(qs + h * vs, v_plus),
    }
    names = {"sie": "semi-implicit Euler", "ee": "explicit Euler"}
    for key, step in steps.items():
        fs.add(f"step_{key}", [("s", s), ("u", u), ("lam", lam), ("h", h), ("p", p)],
               ("s_next", step), wrt=["s", "u", "lam", "h"],
               doc=f"One {names[key]} step; its Jacobian is the discrete linearization.")
        fs.add(f"defect_{key}",
               [("s", s), ("u", u), ("lam", lam), ("h", h), ("s_next", s_next), ("p", p)],
               ("defect", s_next - step), wrt=["s", "u", "lam", "h", "s_next"], hessian=True,
               doc=f"Interval defect s_next - step_{key}(s, u, lam, h).")

    # -- contact constraints of one interval ------------------------------
    q_prev, q_next = sym("q", nq), sym("q_next", nq)
    phi = gaps(q_next, v, zero_u, zero_lam, p)
    lt = ca.vertcat(*[lam[2 * i] for i in range(ncp)])
    ln = ca.vertcat(*[lam[2 * i + 1] for i in range(ncp)])
    fs.add("contact_normal", [("q_next", q_next), ("lam", lam), ("p", p)],
           ("normal", ca.vertcat(phi, phi * ln)), wrt=["q_next", "lam"], hessian=True,
           doc="Rows [phi_i(q_next); phi_i * ln_i]: gap (>= -pen_max) and relaxed complementarity (<= eps).")
    fs.add("friction_cone", [("lam", lam), ("p", p)],
           ("cone", ca.vertcat(mu * ln - lt, mu * ln + lt)), wrt=["lam"], hessian=True,
           doc="Rows [mu ln_i - lt_i; mu ln_i + lt_i], each >= 0.")

    slack = sym("slack", 3 * ncp)
    lp, lm, gamma = slack[:ncp], slack[ncp:2 * ncp], slack[2 * ncp:]
    x_index = [2 * i for i in range(ncp)]
    pos_next = positions(q_next, v, zero_u, zero_lam, p)
    pos_prev = positions(q_prev, v, zero_u, zero_lam, p)
    psi = ca.vertcat(*[(pos_next[k] - pos_prev[k]) / h for k in x_index])
    dissipation_plus, dissipation_minus = gamma + psi, gamma - psi
    cone_gap = mu * ln - lp - lm
    fs.add("coulomb",
           [("q", q_prev), ("q_next", q_next), ("lam", lam), ("slack", slack), ("h", h), ("p", p)],
           ("coulomb", ca.vertcat(
               lt - (lp - lm),
               dissipation_plus, dissipation_minus, cone_gap,
               lp * dissipation_plus, lm * dissipation_minus, gamma * cone_gap)),
           wrt=["q", "q_next", "lam", "slack", "h"], hessian=True,
           doc="Maximal-dissipation Coulomb rows with slack (lp, lm, gamma): "
               "[lt - (lp - lm) = 0; gamma + psi >= 0; gamma - psi >= 0; mu ln - lp - lm >= 0; "
               "lp (gamma + psi) <= eps; lm (gamma - psi) <= eps; gamma (mu ln - lp - lm) <= eps], "
               "psi = chord sliding velocity of each point over the interval.")

    # -- brakes (only models that declare one) ----------------------------
    if system.brakes:
        brake_jac = _retarget(system, lambda lam: system.brake_jacobian())
        fs.add("brake_jacobian", [("q", q), ("p", p)], ("Jb", brake_jac(q, v, zero_u, zero_lam, p)),
               doc="d(coordinate)/dq of every brake, one row each: the braked joints' rates are Jb v.")
        qn, vn = split(s_next)
        rates = ca.mtimes(brake_jac(qn, vn, zero_u, zero_lam, p), vn)
        torques = ca.vertcat(*[u[i] for i in system.brake_indices()])
        fs.add("brake_power", [("s_next", s_next), ("u", u), ("p", p)], ("power", torques * rates),
               wrt=["s_next", "u"], hessian=True,
               doc="Per brake, its torque times its joint's rate at the end of the interval: <= 0 keeps the brake dissipative.")

    # -- drawing ------------------------------------------------------------
    shape_values, _ = system.shape_values()
    if shape_values:
        draw = ca.Function("draw", [system.q, system.p], [ca.vertcat(*shape_values)])
        fs.add("drawing", [("q", q), ("p", p)], ("shapes", draw(q, p)),
               doc="The model's shapes in world coordinates, stacked as the manifest's `drawing` lists them.")

    # -- objective terms ---------------------------------------------------
    fs.add("effort", [("u", u), ("h", h)], ("effort", h * ca.dot(u, u)), wrt=["u", "h"], hessian=True,
           doc="Control effort of one interval, h |u|^2.")
    s_ref, weights = sym("s_ref", nx), sym("w", nx)
    fs.add("state_cost", [("s", s), ("s_ref", s_ref), ("w", weights)],
           ("cost", ca.dot(weights, (s - s_ref) ** 2)), wrt=["s"], hessian=True,
           doc="Weighted squared distance of a state from a target, sum w_i (s_i - s_ref_i)^2 (a receding horizon's cost).")
    n_intervals = sym("n_intervals", 1)
    fs.add("inverse_duration", [("h", h), ("n_intervals", n_intervals)],
           ("inverse_duration", 1 / (n_intervals * h)), wrt=["h"], hessian=True,
           doc="1 / (N h): the average speed objective's time factor.")
