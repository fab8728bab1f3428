"""The hybrid feedback law of Section 4 that realises one transition of the abstraction.

Given agent i's cell configuration (its cell l_i and its neighbours' cells l_j), its
current state x_i0 in l_i and a target point x in the ball B(chi_i(dt); r_i), the law
(feedback:ki1..3), (vector:wi)

    v_i(t, x_i, x_j) = f_i(chi_i(t), x_{l_j,G}) - f_i(x_i, x_j) + (x_{l_i,G} - x_i0) / dt
                       + lambda(i) w_i,       w_i = (x - chi_i(dt)) / (lambda(i) dt),

drives x_i to x at time dt while the neighbours run their own laws, with |v_i| < v_max(i)
when the certificate's conditions hold. chi_i is the reference trajectory
(reference:trajectory), integrated once with a tight-tolerance Runge-Kutta method
(scipy's DOP853) and evaluated from its dense output.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

from certify.abstraction.transition_system import Abstraction, Configuration

__all__ = ["FeedbackLaw", "feedback_law"]


@dataclass(frozen=True)
class FeedbackLaw:
    """v_i(t, x_i, x_j) for one agent and one transition; call it with t in [0, dt]."""

    agent: int
    dt: float
    lam: float
    x0: np.ndarray
    target: np.ndarray
    reference: np.ndarray
    neighbour_references: np.ndarray
    chi_end: np.ndarray
    _ab: Abstraction
    _chi: object

    def chi(self, t: float) -> np.ndarray:
        """The reference trajectory chi_i(t)."""
        out: np.ndarray = self._chi(t)  # type: ignore[operator]
        return out

    @property
    def w(self) -> np.ndarray:
        """w_i = (x - chi_i(dt)) / (lambda(i) dt) (vector:wi)."""
        out: np.ndarray = (self.target - self.chi_end) / (self.lam * self.dt)
        return out

    def __call__(self, t: float, x_i: Sequence[float], x_j: Sequence[float]) -> np.ndarray:
        """The input v_i at time t, own state x_i and stacked neighbour states x_j."""
        flows = self._ab.flows
        chi = self.chi(t)[None, :]
        g_ref = flows.evaluate_agent(self.agent, chi, self.neighbour_references[None, :])[0]
        g_now = flows.evaluate_agent(
            self.agent, np.asarray(x_i, float)[None, :], np.asarray(x_j, float)[None, :]
        )[0]
        out: np.ndarray = g_ref - g_now + (self.reference - self.x0) / self.dt + self.lam * self.w
        return out


def feedback_law(
    ab: Abstraction,
    agent: str | int,
    configuration: Configuration,
    x0: Sequence[float],
    target: Sequence[float],
) -> FeedbackLaw:
    """The feedback law of ``agent`` for one transition.

    Raises
    ------
    ValueError
        When x0 is not in the configuration's own cell, or the target is not in the
        guaranteed ball B(c; r_i - w) around the enclosure of chi_i(dt).
    """
    i = ab.index(agent)
    blocks = ab.configuration_agents(i)
    if len(configuration) != len(blocks):
        raise ValueError(f"The configuration needs {len(blocks)} cells, got {len(configuration)}.")
    own = ab.cells[i]
    if own.locate_float(tuple(float(v) for v in x0)) != configuration[0]:
        raise ValueError(f"x0 = {list(x0)} is not in the cell {configuration[0].key()}.")
    refs = [
        np.array([float(v) for v in ab.reference(j, c)])
        for j, c in zip(blocks, configuration, strict=True)
    ]
    y = np.concatenate(refs[1:]) if len(refs) > 1 else np.zeros(0)
    lo, hi = ab.reference_enclosure(i, [configuration])
    center, radius = ab.target_ball(i, lo[0], hi[0])
    tgt = np.asarray(target, dtype=float)
    if float(np.linalg.norm(tgt - np.array([float(v) for v in center]))) >= float(radius):
        raise ValueError(
            f"The target {tgt.tolist()} is not in the guaranteed ball around chi_i(dt) "
            f"(centre {[float(v) for v in center]}, radius {float(radius):.6g})."
        )
    dt = float(ab.dt)
    sol = solve_ivp(
        lambda _t, z: ab.flows.evaluate_agent(i, z[None, :], y[None, :])[0],
        (0.0, dt),
        refs[0],
        method="DOP853",
        rtol=1e-12,
        atol=1e-14,
        dense_output=True,
    )
    return FeedbackLaw(
        agent=i,
        dt=dt,
        lam=float(ab.lam[i]),
        x0=np.asarray(x0, dtype=float),
        target=tgt,
        reference=refs[0],
        neighbour_references=y,
        chi_end=sol.y[:, -1],
        _ab=ab,
        _chi=sol.sol,
    )
