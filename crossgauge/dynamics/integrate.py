"""Fixed-step explicit Runge-Kutta 4 for the wheelset model.

The right-hand side is indexed by stage k (2n at t_n, 2n+1 at t_n + dt/2, 2n+2 at
t_n + dt), so everything that depends only on the known axle position x(t) = x0 + V t
(irregularities, the x cell of the contact table) is precomputed once per run. RK4 is
chosen over Newmark-β because the contact forces are strongly non-linear (Hertz, the
wing-nose jump) and an explicit method needs no iteration; its stability limit ω dt < 2.8
is far from the fastest mode (~5000 rad/s × 2e-5 s = 0.1).
"""

from __future__ import annotations

__all__ = ["rk4"]


def rk4(rhs, s0, dt: float, n_steps: int, record: list, progress=None):
    """Integrate ds/dt = rhs(k, s) with n_steps RK4 steps of dt (s).

    rhs(k, s, rec=None) -> list of derivatives; with rec a list, the signals at that state
    are appended (done once per step, at the first stage, i.e. at t_n).
    s0 : list of floats. record : list that receives n_steps + 1 signal rows (t_0 .. t_N).
    progress : optional callable(done_steps, n_steps), called every 1000 steps.
    Returns (states, final_state): states a list of the n_steps + 1 state lists.
    """
    s = list(s0)
    h = dt
    h2 = 0.5 * dt
    h6 = dt / 6.0
    states = [s]
    # zip over the state lists: the same arithmetic as indexing, fewer interpreter steps
    for step in range(n_steps):
        k0 = 2 * step
        k1 = rhs(k0, s, record)
        k2 = rhs(k0 + 1, [a + h2 * b for a, b in zip(s, k1)])
        k3 = rhs(k0 + 1, [a + h2 * b for a, b in zip(s, k2)])
        k4 = rhs(k0 + 2, [a + h * b for a, b in zip(s, k3)])
        s = [a + h6 * (b + 2.0 * (c + d) + e) for a, b, c, d, e in zip(s, k1, k2, k3, k4)]
        states.append(s)
        if progress is not None and (step + 1) % 1000 == 0:
            progress(step + 1, n_steps)
    rhs(2 * n_steps, s, record)
    return states, s
