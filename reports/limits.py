"""What limits a design: the agent with the most cells, the condition that binds it, the
term that dominates that condition, and what would coarsen it.

The design maximises the cells' diameters under the theorem's strict inequalities, so the
agent with the most cells is held by one of them: the one with the smallest relative slack.
Each of those inequalities weighs the neighbours' coupling, L_1(i) times a neighbourhood
quantity, against the agent's own Lipschitz constant L_2(i); which of the two is larger says
what to change. Computed from a certificate's record only (no bounds are recomputed).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from certify.certificate.record import AgentRecord, CertificateRecord
from certify.theorem import INEQUALITIES

__all__ = ["ENUMERABLE", "DesignLimits", "design_limits", "limits_line"]

#: Configurations of a transition system TS_i that ``certify abstraction`` lists by default.
ENUMERABLE = 100_000

_CONDITION = {c.key: f"{c.title} (eq. {c.number})" for c in INEQUALITIES}


@dataclass(frozen=True)
class DesignLimits:
    """The limiting agent, its binding condition and what to try."""

    agent: str
    log10_cells: float
    log10_total: float
    log10_configurations: float
    condition: str
    relative_slack: float | None
    dominant: str
    options: tuple[str, ...]

    @property
    def enumerable(self) -> bool:
        """Whether the agent's transition system can be listed (at most :data:`ENUMERABLE`
        configurations)."""
        return self.log10_configurations <= math.log10(ENUMERABLE)


def _dominant(view: CertificateRecord, a: AgentRecord, condition: str) -> str:
    """Which term of the binding condition is the larger, with its numbers."""
    L1, L2 = a.L1.upper, a.L2.upper
    lam_v = float(a.lam * a.v_max)
    if condition == "d_max_B1":
        coupling, own = L1 * a.mu_bold, L2
        pair = (
            f"L₁·𝛍 = {coupling:.3g} (𝛍, bold μ: the neighbours' diameter ratios combined) "
            f"against L₂ = {own:.3g}"
        )
    else:
        coupling, own = L1 * a.M_bold, L2 * lam_v
        pair = (
            f"L₁·𝐌 = {coupling:.3g} (𝐌, bold M: the neighbours' speed bounds combined) "
            f"against L₂·λ·v_max = {own:.3g}"
        )
    if coupling >= own:
        return f"the coupling dominates: {pair}"
    return f"the agent's own dynamics dominate: {pair}"


def design_limits(view: CertificateRecord) -> DesignLimits | None:
    """The limits of a certified design (None for a rejected one or an empty network)."""
    if not view.certified or not view.agents:
        return None
    cells = {a.name: view.log10_cells(a) for a in view.agents}
    a = max(view.agents, key=lambda x: cells[x.name])
    by_name = {x.name: x for x in view.agents}
    configurations = cells[a.name] + sum(cells[j] for j in a.neighbors if j in by_name)
    binding = min(
        a.conditions,
        key=lambda c: math.inf if c.relative_slack is None else c.relative_slack,
        default=None,
    )
    condition = binding.name if binding is not None else ""
    steps = view.steps
    options = [
        f"more reach steps (--steps {2 * steps}; now {steps}): smaller reach sets give "
        "smaller M, L₁, L₂"
        + (
            " (the choice found little to gain)"
            if any(w in view.steps_choice for w in ("only", "gain"))
            else ""
        ),
        f"a shorter horizon T (now {float(view.T):g}): smaller reach sets, fewer cells",
        f"a smaller λ({a.name}) (now {float(a.lam):g}): a wider time-step interval, at the cost "
        "of reaching fewer cells per step",
    ]
    worst = max((a.M, a.L1, a.L2), key=lambda b: b.gap)
    if worst.stopped == "budget":
        # More boxes, not a smaller tol: this search stopped at its budget above tol.
        options.append(
            f"a larger --max-boxes (a bound of this agent stopped at its budget of boxes at "
            f"gap {100 * worst.gap:.3g}%): tighter M, L₁, L₂"
        )
    elif worst.gap > view.tol or worst.gap > 0.01:
        options.append(
            f"a tighter --tol (its largest gap is {100 * worst.gap:.2g}%): tighter M, L₁, L₂"
        )
    return DesignLimits(
        a.name,
        cells[a.name],
        view.product_log10_states,
        configurations,
        _CONDITION.get(condition, condition),
        None if binding is None else binding.relative_slack,
        _dominant(view, a, condition) if condition else "",
        tuple(options),
    )


def limits_line(view: CertificateRecord) -> str:
    """One terminal line: who and what limit the design ('' for a rejected certificate)."""
    lim = design_limits(view)
    if lim is None:
        return ""
    slack = "" if lim.relative_slack is None else f", relative slack {lim.relative_slack:.2g}"
    ts = (
        "TS enumerable"
        if lim.enumerable
        else f"TS has ~10^{lim.log10_configurations:.1f} configurations (post on demand)"
    )
    return (
        f"limits the design: agent {lim.agent} (10^{lim.log10_cells:.1f} cells, {ts}), held by "
        f"{lim.condition}{slack}; {lim.dominant}"
    )
