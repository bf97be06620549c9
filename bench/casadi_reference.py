#!/usr/bin/env python3
"""Reference solve of the cube's trajectory-optimization benchmarks in CasADi.

The same NLP as the Rust transcription (src/trajopt/mod.rs,
../shared/FORMULATION.md sections 1-3), written the way one would write it
directly in CasADi's Python API and solved with CasADi's bundled Ipopt:

- the strict preset of `swing-up` or `roll`, cone friction (or Coulomb
  with maximal dissipation), semi-implicit Euler, N intervals;
- the same decision vector in the same order (s_0..s_N, then per interval
  u_k, the 8 forces lam_k (and the 12 Coulomb slacks), then the shared h),
  the same bounds, the same constraint rows in the same order with the same
  row bounds, the same objective;
- the same naive initial guess, the same eps continuation 1e-2, 1e-4, 9e-7 with
  primal-dual warm starts, the same Ipopt options, the same stop on primal
  feasibility for a problem without objective, the same one retry of a
  failed stage and the same inserted relaxation after a stage that fails
  twice.

The model is typed in from FORMULATION.md section 1 (constant mass matrix,
closed-form tau and corner kinematics); CasADi derives the contact Jacobian,
the constraint Jacobian and the exact Lagrangian Hessian from SX.

Only the nlpsol calls are timed (time.perf_counter); building the
expressions and the solvers is reported separately as build_seconds.
Success is decided from residuals recomputed at the returned trajectory,
not from Ipopt's status alone.

Prints one JSON line on stdout, e.g.

    python bench/casadi_reference.py --problem roll --knots 100

Needs only the Python standard library and casadi (3.8.2 is what the
benchmark was written against).
"""

import argparse
import json
import math
import sys
import time

import casadi as ca
import numpy as np

# --- the model (FORMULATION.md section 1, default parameters) -------------

PARAMS = {
    "m_c": 0.5, "m_w": 0.5, "I_c": 0.5, "I_w": 0.5,
    "b_c": 0.5, "b_w": 0.5, "g": 9.81, "L": 1.0, "mu": 0.1,
}

# Corners in body coordinates, units of a = L/2, counter-clockwise from A.
CORNERS = [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)]
NQ, NX, NC = 4, 8, 4
NF = 2 * NC           # (lt, ln) per corner, ground frame
NSLACK = 3 * NC       # Coulomb: lp, lm, gamma per corner

# The strict preset (src/trajopt/config.rs).
T_MIN, T_MAX = 0.5, 15.0
# The midpoint of T's bounds, as the naive guess of FORMULATION.md and the
# cube's problems (src/problems/cube.rs).
T_GUESS = (T_MIN + T_MAX) / 2
U_MAX, F_MAX = 1000.0, 100.0
PEN_MAX, DEFECT_TOL = 0.0, 0.0
EPS_START, EPS_END, EPS_FACTOR = 1e-2, 9e-7, 0.01
# A converged stage at eps <= EPS_ACCEPT is the answer if the later ones fail.
EPS_ACCEPT = 1e-6
ACCEPT_TOL = 1e-6
# Ipopt's default, which neither side changes: the feasibility stop measures
# inequality rows against bounds relaxed by it.
BOUND_RELAX_FACTOR = 1e-8

IPOPT_BASE = {
    "tol": 1e-8,
    "constr_viol_tol": 1e-9,
    "acceptable_tol": 1e-5,
    "acceptable_iter": 15,
    "acceptable_constr_viol_tol": 1e-9,
    "max_iter": 3000,
    "print_level": 0,
    "sb": "yes",
    "option_file_name": "",
}
WARM_PUSH = 1e-6
MAX_INSERTED_STAGES = 2  # relaxations inserted after failed stages, per solve


def eps_schedule():
    """The relaxations of the continuation, as TrajoptConfig::eps_schedule."""
    out, e = [], EPS_START
    # A step that would land within a factor 2 of EPS_END goes to it.
    while e > 2.0 * EPS_END and len(out) < 50:
        out.append(e)
        e *= EPS_FACTOR
    out.append(EPS_END)
    return out


class Cube:
    """Closed-form model functions of the planar reaction-wheel cube, in SX."""

    def __init__(self, p):
        self.p = p
        m = p["m_c"] + p["m_w"]
        a = p["L"] / 2.0
        q = ca.SX.sym("q", NQ)
        v = ca.SX.sym("v", NQ)
        u = ca.SX.sym("u")
        lam = ca.SX.sym("lam", NF)
        h = ca.SX.sym("h")
        x, y, th = q[0], q[1], q[2]
        c, s = ca.cos(th), ca.sin(th)
        # p_i(q) = (x, y) + R(theta) c_i, stacked (x_A, y_A, x_B, ...).
        points = ca.vertcat(*[
            ca.vertcat(x + c * bx * a - s * by * a, y + s * bx * a + c * by * a)
            for bx, by in CORNERS
        ])
        J = ca.jacobian(points, q)
        # M = [[m,0,0,0],[0,m,0,0],[0,0,I_c+I_w,I_w],[0,0,I_w,I_w]], inverted in closed form.
        Ic, Iw = p["I_c"], p["I_w"]
        Minv = ca.DM([
            [1 / m, 0, 0, 0],
            [0, 1 / m, 0, 0],
            [0, 0, 1 / Ic, -1 / Ic],
            [0, 0, -1 / Ic, (Ic + Iw) / (Ic * Iw)],
        ])
        tau = ca.vertcat(0, -m * p["g"], -p["b_c"] * v[2], u - p["b_w"] * v[3])
        vdot = ca.mtimes(Minv, tau + ca.mtimes(J.T, lam))
        v_plus = v + h * vdot
        s_next = ca.vertcat(q + h * v_plus, v_plus)          # semi-implicit Euler
        st = ca.vertcat(q, v)
        self.step = ca.Function("step_sie", [st, u, lam, h], [s_next])
        self.points = ca.Function("contact_points", [q], [points])
        self.weight = m * p["g"]
        self.a = a


# --- the transcription (src/trajopt/mod.rs, Transcription::build) ---------

def boundary(problem, a):
    """(start, end, periodic velocity, max height); None = free."""
    if problem == "swing-up":
        return ([0.0, a, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
                [-a, a * math.sqrt(2.0), math.pi / 4, None, 0.0, 0.0, 0.0, 0.0],
                False, a * math.sqrt(2.0))
    # roll: the wheel angle is fixed at the start only to remove a free rotation.
    return ([0.0, a, 0.0, 0.0, None, None, None, None],
            [-2.0 * a, a, math.pi / 2, None, None, None, None, None],
            True, None)


class Problem:
    def __init__(self, problem, knots, friction, model):
        self.problem, self.N, self.friction, self.model = problem, knots, friction, model
        N, inf, p = knots, math.inf, model.p
        mu = p["mu"]
        coulomb = friction == "coulomb"

        # Decision variables, in the Rust layout.
        S = [ca.SX.sym(f"s_{k}", NX) for k in range(N + 1)]
        U = [ca.SX.sym(f"u_{k}") for k in range(N)]
        LAM = [ca.SX.sym(f"lam_{k}", NF) for k in range(N)]
        SL = [ca.SX.sym(f"slack_{k}", NSLACK) for k in range(N)] if coulomb else []
        H = ca.SX.sym("h")
        parts = list(S)
        for k in range(N):
            parts += [U[k], LAM[k]] + ([SL[k]] if coulomb else [])
        parts.append(H)
        w = ca.vertcat(*parts)
        nw = w.numel()

        # Index of each block, for bounds and the guess.
        self.i_s = [k * NX for k in range(N + 1)]
        off, self.i_u, self.i_lam, self.i_sl = (N + 1) * NX, [], [], []
        for k in range(N):
            self.i_u.append(off)
            self.i_lam.append(off + 1)
            off += 1 + NF
            if coulomb:
                self.i_sl.append(off)
                off += NSLACK
        self.i_h = off
        assert off + 1 == nw

        lbw, ubw = [-inf] * nw, [inf] * nw
        lbw[self.i_h], ubw[self.i_h] = T_MIN / N, T_MAX / N
        for k in range(N):
            lbw[self.i_u[k]], ubw[self.i_u[k]] = -U_MAX, U_MAX
            for c in range(NC):
                lbw[self.i_lam[k] + 2 * c], ubw[self.i_lam[k] + 2 * c] = -F_MAX, F_MAX
                lbw[self.i_lam[k] + 2 * c + 1], ubw[self.i_lam[k] + 2 * c + 1] = 0.0, F_MAX
            if coulomb:
                for j in range(NSLACK):
                    lbw[self.i_sl[k] + j], ubw[self.i_sl[k] + j] = 0.0, inf
        start, end, periodic, ymax = boundary(problem, model.a)
        for i in range(NX):
            if start[i] is not None:
                lbw[self.i_s[0] + i] = ubw[self.i_s[0] + i] = start[i]
            if end[i] is not None:
                lbw[self.i_s[N] + i] = ubw[self.i_s[N] + i] = end[i]
        if ymax is not None:
            for k in range(N + 1):
                ubw[self.i_s[k] + 1] = min(ubw[self.i_s[k] + 1], ymax)
        self.lbw, self.ubw = lbw, ubw

        # Constraints, row by row in the Rust order.
        g, lbg, ubg, comp = [], [], [], []

        def rows(expr, lo, hi, complementarity=False):
            for i in range(expr.numel()):
                if complementarity:
                    comp.append(len(lbg))
                g.append(expr[i])
                lbg.append(lo)
                ubg.append(hi)

        eps0 = eps_schedule()[0]
        q = [S[k][:NQ] for k in range(N + 1)]
        pts = [model.points(q[k]) for k in range(N + 1)]
        for k in range(N):
            lam = LAM[k]
            lt = ca.vertcat(*[lam[2 * c] for c in range(NC)])
            ln = ca.vertcat(*[lam[2 * c + 1] for c in range(NC)])
            rows(S[k + 1] - model.step(S[k], U[k], lam, H), -DEFECT_TOL, DEFECT_TOL)
            phi = ca.vertcat(*[pts[k + 1][2 * c + 1] for c in range(NC)])
            rows(phi, -PEN_MAX, inf)
            rows(phi * ln, -inf, eps0, complementarity=True)
            if not coulomb:
                rows(mu * ln - lt, 0.0, inf)
                rows(mu * ln + lt, 0.0, inf)
            else:
                sl = SL[k]
                lp, lm, gam = sl[:NC], sl[NC:2 * NC], sl[2 * NC:]
                psi = ca.vertcat(*[(pts[k + 1][2 * c] - pts[k][2 * c]) / H for c in range(NC)])
                plus, minus, cone = gam + psi, gam - psi, mu * ln - lp - lm
                rows(lt - (lp - lm), 0.0, 0.0)
                rows(plus, 0.0, inf)
                rows(minus, 0.0, inf)
                rows(cone, 0.0, inf)
                rows(lp * plus, -inf, eps0, complementarity=True)
                rows(lm * minus, -inf, eps0, complementarity=True)
                rows(gam * cone, -inf, eps0, complementarity=True)
        # Corner A held where it starts, both coordinates.
        for k in range(1, N + 1):
            rows(pts[k][0:2] - pts[0][0:2], 0.0, 0.0)
        if periodic:
            rows(S[N][NQ:] - S[0][NQ:], 0.0, 0.0)
        self.lbg, self.ubg, self.comp_rows = lbg, ubg, comp

        # Objective.
        if problem == "roll":
            f = ca.sum1(ca.vertcat(*[H * U[k] ** 2 for k in range(N)]))
            self.has_objective = True
        else:
            f = ca.SX(0)
            self.has_objective = False

        self.nlp = {"x": w, "f": f, "g": ca.vertcat(*g)}
        self.nw, self.ng = nw, len(g)
        self.periodic = periodic
        self.w0 = self.naive_guess(start, end)

    def naive_guess(self, start, end):
        """A straight line in q over T_GUESS with its rates, no torque, the
        weight on corner A, h = T_GUESS / N (mod.rs naive_guess)."""
        N = self.N
        w0 = [0.0] * self.nw
        q0 = [start[i] if start[i] is not None else 0.0 for i in range(NQ)]
        q1 = [end[i] if end[i] is not None else q0[i] for i in range(NQ)]
        rate = [(q1[i] - q0[i]) / T_GUESS for i in range(NQ)]
        for k in range(N + 1):
            fr = k / N
            for i in range(NQ):
                w0[self.i_s[k] + i] = q0[i] + fr * (q1[i] - q0[i])
                w0[self.i_s[k] + NQ + i] = rate[i]
            for i in range(NQ, NX):
                if k == 0 and start[i] is not None:
                    w0[self.i_s[k] + i] = start[i]
                if k == N and end[i] is not None:
                    w0[self.i_s[k] + i] = end[i]
        for k in range(N):
            w0[self.i_lam[k] + 1] = self.model.weight
        w0[self.i_h] = T_GUESS / N
        # Fixed variables keep their fixed values.
        for i in range(self.nw):
            if self.lbw[i] == self.ubw[i]:
                w0[i] = self.lbw[i]
        return w0

    def split(self, w):
        N = self.N
        states = [w[self.i_s[k]:self.i_s[k] + NX] for k in range(N + 1)]
        inputs = [w[self.i_u[k]] for k in range(N)]
        forces = [w[self.i_lam[k]:self.i_lam[k] + NF] for k in range(N)]
        slacks = [w[self.i_sl[k]:self.i_sl[k] + NSLACK] for k in range(len(self.i_sl))]
        return states, inputs, forces, slacks, w[self.i_h]

    def residuals(self, w):
        """As Residuals::compute: from the model functions at the trajectory."""
        states, inputs, forces, slacks, h = self.split(w)
        mu, N = self.model.p["mu"], self.N
        pts = [self.model.points(ca.DM(s[:NQ])).nonzeros() for s in states]
        r = dict(defect=0.0, complementarity=0.0, friction=0.0, penetration=0.0,
                 bounds=0.0, pin=0.0, periodicity=0.0)
        for k in range(N):
            nxt = self.model.step(ca.DM(states[k]), inputs[k], ca.DM(forces[k]), h).nonzeros()
            for i in range(NX):
                r["defect"] = max(r["defect"], abs(nxt[i] - states[k + 1][i]))
            lam = forces[k]
            for c in range(NC):
                phi, lt, ln = pts[k + 1][2 * c + 1], lam[2 * c], lam[2 * c + 1]
                r["penetration"] = max(r["penetration"], -phi)
                r["complementarity"] = max(r["complementarity"], phi * ln)
                r["friction"] = max(r["friction"], abs(lt) - mu * ln)
            if slacks:
                sl = slacks[k]
                for c in range(NC):
                    lp, lm, gam = sl[c], sl[NC + c], sl[2 * NC + c]
                    psi = (pts[k + 1][2 * c] - pts[k][2 * c]) / h
                    plus, minus, cone = gam + psi, gam - psi, mu * lam[2 * c + 1] - lp - lm
                    r["friction"] = max(r["friction"], abs(lam[2 * c] - (lp - lm)), -plus, -minus, -cone)
                    r["complementarity"] = max(r["complementarity"], lp * plus, lm * minus, gam * cone)
            r["pin"] = max(r["pin"], abs(pts[k + 1][0] - pts[0][0]), abs(pts[k + 1][1] - pts[0][1]))
        for v, lo, hi in zip(w, self.lbw, self.ubw):
            r["bounds"] = max(r["bounds"], lo - v, v - hi)
        if self.periodic:
            for i in range(NQ, NX):
                r["periodicity"] = max(r["periodicity"], abs(states[N][i] - states[0][i]))
        return r

    def accept(self, r, eps):
        return (r["defect"] <= DEFECT_TOL + ACCEPT_TOL
                and r["complementarity"] <= eps + ACCEPT_TOL
                and r["friction"] <= ACCEPT_TOL
                and r["penetration"] <= PEN_MAX + ACCEPT_TOL
                and r["bounds"] <= ACCEPT_TOL
                and r["pin"] <= ACCEPT_TOL
                and r["periodicity"] <= ACCEPT_TOL)


# --- the stop on primal feasibility ----------------------------------------

class FeasibilityStop(ca.Callback):
    """Ipopt intermediate callback (nlpsol option `iteration_callback`).

    CasADi hands the callback the current iterate (x, f, g, lam_x, lam_g).
    The test is the Rust one: iter > 0 and the unscaled violation of the
    original constraints at most constr_viol_tol, as Ipopt's own
    constr_viol_tol test measures it: equality rows by |g - b|, inequality
    rows against their bounds relaxed as Ipopt relaxes them (by
    min(constr_viol_tol, bound_relax_factor max(1, |b|))). Ipopt's inf_pr
    (the solver's statistics) is of its scaled internal formulation.
    Returning 1 makes the intermediate callback return false: Ipopt stops
    with User_Requested_Stop at that iterate.
    """

    def __init__(self, nx, ng, tol):
        ca.Callback.__init__(self)
        self.nx, self.ng, self.tol = nx, ng, tol
        self.solver = None
        self.stopped = False
        self.lo = self.hi = None
        self.construct("feasibility_stop", {})

    def set_bounds(self, lbg, ubg):
        """The current stage's constraint bounds, relaxed as Ipopt does."""
        lbg, ubg = np.asarray(lbg, dtype=float), np.asarray(ubg, dtype=float)
        equal = lbg == ubg
        relax = lambda b: np.minimum(self.tol, BOUND_RELAX_FACTOR * np.maximum(1.0, np.abs(b)))
        with np.errstate(invalid="ignore"):
            self.lo = np.where(equal | ~np.isfinite(lbg), lbg, lbg - relax(lbg))
            self.hi = np.where(equal | ~np.isfinite(ubg), ubg, ubg + relax(ubg))

    def get_n_in(self):
        return ca.nlpsol_n_out()

    def get_n_out(self):
        return 1

    def get_name_in(self, i):
        return ca.nlpsol_out(i)

    def get_name_out(self, i):
        return "ret"

    def get_sparsity_in(self, i):
        name = ca.nlpsol_out(i)
        if name == "f":
            return ca.Sparsity.scalar()
        if name in ("x", "lam_x"):
            return ca.Sparsity.dense(self.nx)
        if name in ("g", "lam_g"):
            return ca.Sparsity.dense(self.ng)
        return ca.Sparsity(0, 0)

    def eval(self, arg):
        # One statistics entry per callback, starting at iteration 0.
        if len(self.solver.stats()["iterations"]["inf_pr"]) <= 1:
            return [0]
        g = np.asarray(arg[ca.nlpsol_out().index("g")]).ravel()
        viol = np.max(np.maximum(np.maximum(self.lo - g, g - self.hi), 0.0), initial=0.0)
        if viol <= self.tol:
            self.stopped = True
            return [1]
        return [0]


SUCCESS = {"Solve_Succeeded", "Solved_To_Acceptable_Level", "Feasible_Point_Found"}


def solve(prob, print_level=0, log=None, max_iter=IPOPT_BASE["max_iter"]):
    feasibility = not prob.has_objective
    viol_tol = IPOPT_BASE["constr_viol_tol"]

    solvers = {}
    stop = FeasibilityStop(prob.nw, prob.ng, viol_tol) if feasibility else None

    def solver(kind):
        """kind: cold (first stage), warm (later stages), retry."""
        if kind in solvers:
            return solvers[kind]
        ipopt = dict(IPOPT_BASE, print_level=print_level, max_iter=max_iter)
        if kind == "retry":
            ipopt.update(mu_strategy="monotone", mu_init=1e-2)
        else:
            ipopt["mu_strategy"] = "adaptive"
        if kind == "warm":
            ipopt.update(warm_start_init_point="yes", mu_init=1e-6,
                         warm_start_bound_push=WARM_PUSH, warm_start_bound_frac=WARM_PUSH,
                         warm_start_slack_bound_push=WARM_PUSH,
                         warm_start_slack_bound_frac=WARM_PUSH,
                         warm_start_mult_bound_push=WARM_PUSH)
        # error_on_fail off: a failed stage is handled here (retry), not raised.
        # bound_consistency off (CasADi's default, stated): the Rust side
        # does not clip the returned point into its bounds either.
        opts = {"ipopt": ipopt, "print_time": False, "error_on_fail": False,
                "bound_consistency": False}
        if stop is not None:
            opts["iteration_callback"] = stop
        s = ca.nlpsol(f"reference_{kind}", "ipopt", prob.nlp, opts)
        solvers[kind] = s
        return s

    # Build the two solvers every run needs before the clock starts; a
    # retry's solver is built on demand and its build time is not counted.
    build_seconds = 0.0
    t0 = time.perf_counter()
    solver("cold")
    solver("warm")
    build_seconds += time.perf_counter() - t0

    schedule = eps_schedule()
    ubg = list(prob.ubg)
    x0, lam_x0, lam_g0 = list(prob.w0), None, None
    warm = False
    stages, iters, solve_seconds = [], 0, 0.0
    last = None
    # As the Rust side: a stage that fails after its retry sends the
    # continuation back to the last converged stage, with sqrt(eps_ok * eps)
    # inserted before the failed eps (at most MAX_INSERTED_STAGES times).
    pending = [(eps, False) for eps in schedule]
    # The last converged stage; its eps is the smallest converged so far.
    converged = None
    insertions = 0
    while pending:
        eps, inserted = pending.pop(0)
        for r in prob.comp_rows:
            ubg[r] = eps
        for attempt in range(2):
            retry = attempt == 1
            kind = "retry" if retry else ("warm" if warm else "cold")
            if kind not in solvers:
                t0 = time.perf_counter()
                solver(kind)
                build_seconds += time.perf_counter() - t0
            s = solvers[kind]
            if stop is not None:
                stop.solver = s
                stop.stopped = False
                stop.set_bounds(prob.lbg, ubg)
            args = dict(x0=x0, lbx=prob.lbw, ubx=prob.ubw, lbg=prob.lbg, ubg=ubg)
            if kind == "warm":
                args.update(lam_x0=lam_x0, lam_g0=lam_g0)
            t0 = time.perf_counter()
            sol = s(**args)
            dt = time.perf_counter() - t0
            solve_seconds += dt
            st = s.stats()
            status = st["return_status"]
            n_it = int(st["iter_count"])
            iters += n_it
            stopped = stop is not None and stop.stopped
            ok = status in SUCCESS or (stopped and status == "User_Requested_Stop")
            inf_pr = st.get("iterations", {}).get("inf_pr", [float("nan")])[-1]
            stages.append({"eps": eps, "status": status, "iterations": n_it,
                           "objective": float(sol["f"]), "inf_pr": inf_pr, "seconds": dt,
                           "stopped_on_feasibility": stopped, "retry": retry,
                           "inserted": inserted})
            if log:
                log(f"eps {eps:.0e} {'retry ' if retry else ''}{status} iter {n_it} "
                    f"inf_pr {inf_pr:.2e} f {float(sol['f']):.6g} {dt:.3f} s")
            x0 = sol["x"].nonzeros()
            if ok:
                lam_x0, lam_g0, warm = sol["lam_x"], sol["lam_g"], True
                converged = (eps, x0, lam_x0, lam_g0, status, stopped)
            last = (status, stopped, ok, eps)
            if ok or retry:
                break
        if not last[2]:
            if converged is None or insertions >= MAX_INSERTED_STAGES or converged[0] <= eps:
                break
            insertions += 1
            eps_ok, x0, lam_x0, lam_g0 = converged[:4]
            pending[:0] = [(math.sqrt(eps_ok * eps), True), (eps, False)]

    finished = last[2] and not pending
    from_earlier_stage = (not finished and converged is not None
                          and converged[0] <= EPS_ACCEPT * (1.0 + 1e-9))
    if from_earlier_stage:
        eps, w, _, _, status, stopped = converged
        last = (status, stopped, True, eps)
    else:
        w = x0
    res = prob.residuals(w)
    success = (finished or from_earlier_stage) and prob.accept(res, last[3])
    _, inputs, _, _, h = prob.split(w)
    objective = sum(h * u * u for u in inputs) if prob.has_objective else 0.0
    return {
        "success": bool(success),
        "status": last[0],
        "eps": last[3],
        "from_earlier_stage": from_earlier_stage,
        "stopping_rule": "primal feasibility (no objective)" if feasibility else "ipopt convergence",
        "iterations": iters,
        "solve_seconds": solve_seconds,
        "build_seconds": build_seconds,
        "objective": objective,
        "h": h,
        "total_time": h * prob.N,
        "peak_torque": max(abs(u) for u in inputs),
        "max_defect": res["defect"],
        "max_complementarity": res["complementarity"],
        "max_friction": res["friction"],
        "max_penetration": res["penetration"],
        "max_bounds": res["bounds"],
        "max_pin": res["pin"],
        "max_periodicity": res["periodicity"],
        "stages": stages,
    }


def finite(value):
    """Strict JSON: non-finite numbers (a diverged solve) become null."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: finite(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [finite(v) for v in value]
    return value


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--problem", choices=["swing-up", "roll"], required=True)
    ap.add_argument("--knots", type=int, default=100, help="number of intervals N")
    ap.add_argument("--friction", choices=["cone", "coulomb"], default="cone")
    ap.add_argument("--print-level", type=int, default=0, help="Ipopt print_level (output on stdout)")
    ap.add_argument("--max-iter", type=int, default=IPOPT_BASE["max_iter"], help="Ipopt max_iter per stage")
    ap.add_argument("--verbose", action="store_true", help="one line per stage on stderr")
    a = ap.parse_args(argv)
    if a.knots < 1:
        ap.error("--knots must be at least 1")
    if a.max_iter < 1:
        ap.error("--max-iter must be at least 1")

    t0 = time.perf_counter()
    model = Cube(PARAMS)
    prob = Problem(a.problem, a.knots, a.friction, model)
    model_seconds = time.perf_counter() - t0
    log = (lambda msg: print(msg, file=sys.stderr, flush=True)) if a.verbose else None
    out = solve(prob, print_level=a.print_level, log=log, max_iter=a.max_iter)
    out["build_seconds"] += model_seconds
    result = {
        "problem": a.problem,
        "knots": a.knots,
        "friction": a.friction,
        "success": out.pop("success"),
        "iterations": out.pop("iterations"),
        "solve_seconds": out.pop("solve_seconds"),
        "objective": out.pop("objective"),
        "total_time": out.pop("total_time"),
        "max_defect": out.pop("max_defect"),
        "max_complementarity": out.pop("max_complementarity"),
    }
    result.update(out)
    result["casadi"] = ca.__version__
    result["variables"], result["constraints"] = prob.nw, prob.ng
    print(json.dumps(finite(result), allow_nan=False), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
