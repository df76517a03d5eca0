"""High-accuracy reference for the engine: scipy DOP853, restarted at every contact switch.

Written independently of the engine (the equation is re-typed from docs/model.md,
"Dimensionless equation", in plain numpy), so agreement checks the equation as well as the
integrators.  The state is augmented with the running integrals of Fd and Fd^2, so the averages
are exact to the integrator's tolerance although Fd jumps at p = +-1 (each integration segment
lies inside one regime).
"""
from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp


def series(case, name, t, w):
    s = getattr(case.mesh, name)
    val = np.zeros_like(np.asarray(t, float)) + (0.0 if name == "e" else 1.0)
    dd = np.zeros_like(val)
    for n, (a, ph) in enumerate(zip(s.amplitudes, s.phases), start=1):
        val = val + a * np.cos(n * w * t + ph)
        dd = dd - a * (n * w) ** 2 * np.cos(n * w * t + ph)
    return val, dd


def make_rhs(case, w, regime):
    eta, tp, zeta = case.mesh.eta, case.tp, case.zeta

    def rhs(t, y):
        p, v = y[0], y[1]
        lp, _ = series(case, "lambda_p", t, w)
        lg, _ = series(case, "lambda_g", t, w)
        k, _ = series(case, "k", t, w)
        _, e_dd = series(case, "e", t, w)
        L = (lp**2 + eta * lg**2) / (1 + eta)
        if regime == 0:
            fd = 0.0
        else:
            ks = k * (case.coast_ratio if regime < 0 else 1.0)
            fd = ks * (2 * zeta * v + p - regime)
        acc = tp * lp + eta * tp * lg - e_dd - L * fd
        return [v, acc, fd, fd * fd, L * fd]

    return rhs


def regime_from(p, v):
    if p > 1 or (p == 1 and v >= 0):
        return 1
    if p < -1 or (p == -1 and v <= 0):
        return -1
    return 0


def integrate(case, w, y0, t0, t1, rtol=1e-11, atol=1e-13, max_switches=100000):
    """Integrate (p, v, int Fd, int Fd^2, int L Fd) from t0 to t1 with located switches."""
    y = np.array(y0, dtype=float)
    t = t0
    r = regime_from(y[0], y[1])
    switches = 0
    while t < t1 - 1e-13 * max(1.0, abs(t1)):
        rhs = make_rhs(case, w, r)
        events = []
        if r == 1:
            ev = lambda t, y: y[0] - 1.0  # noqa: E731
            ev.direction = -1
            events.append(ev)
        elif r == -1:
            ev = lambda t, y: y[0] + 1.0  # noqa: E731
            ev.direction = 1
            events.append(ev)
        else:
            ev1 = lambda t, y: y[0] - 1.0  # noqa: E731
            ev1.direction = 1
            ev2 = lambda t, y: y[0] + 1.0  # noqa: E731
            ev2.direction = -1
            events += [ev1, ev2]
        for ev in events:
            ev.terminal = True
        sol = solve_ivp(rhs, (t, t1), y, method="DOP853", rtol=rtol, atol=atol, events=events,
                        max_step=2 * np.pi / max(w, 1.0) / 16)
        if sol.status == 1:
            idx = [i for i, te in enumerate(sol.t_events) if len(te)][0]
            t = float(sol.t_events[idx][0])
            y = np.array(sol.y_events[idx][0], dtype=float)
            # a grazing touch of the boundary at t0 itself is not a switch; step past it
            if r == 1:
                y[0], r = 1.0, 0
            elif r == -1:
                y[0], r = -1.0, 0
            else:
                r = 1 if idx == 0 else -1
                y[0] = float(r)
            switches += 1
            if switches > max_switches:
                raise RuntimeError("too many contact switches")
        else:
            y = sol.y[:, -1].copy()
            t = t1
    return y, switches


def steady_reference(case, w, x0, max_periods=300, tol=1e-10):
    """Steady mean and STD of Fd over one period, iterating the reference period map from x0.

    Returns ``(mean, std, x_periodic, periods_used)``. Meant for period-1 points; the caller
    starts near the orbit (the engine's end state), so few periods are needed.
    """
    T = 2 * np.pi / w
    x = np.array(x0, float)
    for k in range(1, max_periods + 1):
        y, _ = integrate(case, w, [x[0], x[1], 0, 0, 0], 0.0, T)
        xn = y[:2]
        done = np.max(np.abs(xn - x)) <= tol * (1 + np.max(np.abs(xn)))
        x = xn
        if done:
            break
    mean = y[2] / T
    var = y[3] / T - mean**2
    return mean, float(np.sqrt(max(var, 0.0))), x, k


def period_extrema(case, w, x, rtol=1e-11, atol=1e-13):
    """``(p_min, p_max, visited)`` over one period from ``x`` (the periodic state of
    :func:`steady_reference`): the extrema located as events ``v = 0`` of a DOP853 run restarted
    at every contact switch (not read off any grid), and the set of regimes the run visits, a
    regime counting as visited when an extremum reaches it (``p_min < 1`` loses drive contact,
    ``p_min <= -1`` touches the back side) even where the step-end sign checks of the switch
    events would miss a short excursion."""
    T = 2 * np.pi / w
    y = np.array([x[0], x[1]], float)
    t = 0.0
    r = regime_from(y[0], y[1])
    pmin = pmax = y[0]
    visited = {r}
    while t < T - 1e-13 * T:
        rhs = make_rhs(case, w, r)

        def rhs2(tt, yy, rhs=rhs):
            return rhs(tt, [yy[0], yy[1], 0.0, 0.0, 0.0])[:2]

        def turn(tt, yy):
            return yy[1]

        switches = []
        for b, direction, ok in ((1.0, -1, r == 1), (-1.0, 1, r == -1), (1.0, 1, r == 0), (-1.0, -1, r == 0)):
            if ok:
                ev = (lambda tt, yy, b=b: yy[0] - b)
                ev.direction, ev.terminal = direction, True
                switches.append((ev, b))
        sol = solve_ivp(rhs2, (t, T), y, method="DOP853", rtol=rtol, atol=atol,
                        events=[turn] + [e for e, _ in switches], max_step=T / 64)
        for ye in sol.y_events[0]:
            pmin, pmax = min(pmin, ye[0]), max(pmax, ye[0])
        hit = [k for k in range(len(switches)) if len(sol.t_events[k + 1])]
        if hit:
            k = hit[0]
            b = switches[k][1]
            t = float(sol.t_events[k + 1][0])
            y = np.array(sol.y_events[k + 1][0][:2], float)
            y[0] = b
            r = 0 if r != 0 else int(b)
        else:
            y = sol.y[:2, -1].copy()
            t = T
        pmin, pmax = min(pmin, y[0]), max(pmax, y[0])
        visited.add(r)
    if pmin < 1.0:
        visited.add(0)
    if pmin <= -1.0:
        visited.add(-1)
    if pmax >= 1.0:
        visited.add(1)
    return pmin, pmax, visited
