"""Baseline for ``bslip bench``: the same stride written plainly with scipy's solve_ivp.

A straightforward implementation of docs/model.md's stride (SS(1) -> TD(2) -> DS -> TO(1) ->
SS(2) -> TD(1) -> DS -> TO(2), BO placement, terminal events with directions), as a user
would write it with SciPy: Python right-hand side, ``solve_ivp(method="DOP853")`` per phase.
It is kept independent of the compiled engine on purpose (no shared code but the walker's
parameters), so that comparing the two also checks the engine.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import solve_ivp


def _rhs_factory(feet: list[np.ndarray], k: list[float], l0: list[float], m: float,
                 g: float):
    def rhs(_t, y):
        acc = np.array([0.0, 0.0, -g])
        for p, ki, li in zip(feet, k, l0, strict=True):
            d = y[:3] - p
            length = math.sqrt(d @ d)
            acc += ki * (li - length) / (length * m) * d
        return np.concatenate((y[3:], acc))

    return rhs


def _event(fun, direction):
    fun.terminal = True
    fun.direction = direction
    return fun


def stride_solve_ivp(y0: np.ndarray, foot1: np.ndarray, params, rtol: float = 1e-10,
                     atol: float = 1e-12) -> tuple[np.ndarray, np.ndarray, float]:
    """One BO stride with solve_ivp. Returns (y_end, foot1_end, duration);
    raises RuntimeError if the motion is not a walk."""
    k, l0 = list(params.k), list(params.l0)
    alpha, beta = params.alpha, params.beta
    y = np.asarray(y0, dtype=float)
    t = 0.0
    stance = {0: np.asarray(foot1, dtype=float)}
    for s in (0, 1):
        w = 1 - s
        td_height = l0[w] * math.sin(alpha[w])
        rhs = _rhs_factory([stance[s]], [k[s]], [l0[s]], params.m, params.g)
        td = _event(lambda _t, yy, h=td_height: yy[2] - h, -1)
        fly = _event(lambda _t, yy, p=stance[s], L=l0[s]: math.dist(yy[:3], p) - L, 1)
        sol = solve_ivp(rhs, (t, t + 5.0), y, method="DOP853", events=(td, fly), rtol=rtol,
                        atol=atol)
        if sol.status != 1 or len(sol.t_events[0]) == 0:
            raise RuntimeError("no touchdown")
        t, y = float(sol.t_events[0][0]), sol.y_events[0][0]
        psi = math.atan2(y[4], y[3])
        u = np.array([math.cos(alpha[w]) * math.cos(psi - beta[w]),
                      math.cos(alpha[w]) * math.sin(psi - beta[w]), -math.sin(alpha[w])])
        foot = y[:3] + (y[2] / -u[2]) * u
        foot[2] = 0.0
        stance[w] = foot
        feet = [stance[0], stance[1]]
        rhs = _rhs_factory(feet, k, l0, params.m, params.g)
        to = _event(lambda _t, yy, p=stance[s], L=l0[s]: math.dist(yy[:3], p) - L, 1)
        sol = solve_ivp(rhs, (t, t + 5.0), y, method="DOP853", events=(to,), rtol=rtol,
                        atol=atol)
        if sol.status != 1:
            raise RuntimeError("no takeoff")
        t, y = float(sol.t_events[0][0]), sol.y_events[0][0]
        del stance[s]
    return y, stance[0], t
