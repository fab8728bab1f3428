"""The theorem the certificate instantiates, stated with the paper's equation labels."""

from __future__ import annotations

from reports.document import (
    Document,
    Math,
)
from reports.sections.common import (
    paragraph,
    rich,
)

__all__ = ["theorem"]


def theorem(doc: Document) -> None:
    """Theorem 5.1 as the certificate applies it: the setting, the conditions, the claim."""
    doc.heading(1, "The theorem being certified")
    _setting(doc)
    _conditions(doc)
    _conclusion(doc)


def _setting(doc: Document) -> None:
    """The dynamics, the reach sets and the bounds the conditions use."""
    paragraph(
        doc,
        "Theorem 5.1 of Boskos and Dimarogonas, “Online "
        "Abstractions for Interconnected Multi-Agent Control Systems”. Each agent i follows ",
        Math(r"\dot x_i = f_i(x_i, x_{j(i)}) + v_i", "dot(x)_i = f_i (x_i, x_(j(i))) + v_i"),
        " (eq. 3.1, the agents' dynamics) with free inputs ",
        Math(r"\|v_i(t)\| \le v_{\max}(i)", "norm(v_i (t)) <= v_max (i)"),
        " (eq. 3.3, the input bound). R_i are open reach sets containing every trajectory over "
        "[0, T] "
        "(here growth balls, verified), and the bounds are taken over them:",
    )
    doc.bullets(
        [
            rich(
                Math(r"M(i) \ge \sup |f_i|", "M(i) >= sup abs(f_i)"),
                " over R_i([0,T]) and the neighbours' R_j([0,T]) (eq. 3.5, the bound on |f_i|);",
            ),
            rich(
                Math(r"L_1(i)", "L_1 (i)"),
                ", ",
                Math(r"L_2(i)", "L_2 (i)"),
                ": Lipschitz constants of f_i in the stacked neighbour states and in the own "
                "state, over the inflated set ",
                Math(r"R_i^{c_i(\tau)}([0,T-\tau])", "R_i^(c_i (tau)) ([0, T - tau])"),
                " and the neighbours' R_j([0,T]) (eq. 3.11, the Lipschitz bound in the "
                "neighbours' states), (eq. 3.12, the Lipschitz bound in the own state); "
                "certified as suprema of the spectral norms of the Jacobian blocks;",
            ),
            rich(
                Math(
                    r"\mathbf{M}(i) = \big(\sum_{j \in N_i} (M(j) + v_{\max}(j))^2\big)^{1/2}",
                    "bold(M)(i) = (sum_(j in N_i) (M(j) + v_max (j))^2)^(1\\/2)",
                ),
                " and ",
                Math(
                    r"\boldsymbol{\mu}(i) = \big(\sum_{j \in N_i} \mu(j,i)^2\big)^{1/2}",
                    "bold(mu)(i) = (sum_(j in N_i) mu(j,i)^2)^(1\\/2)",
                ),
                ".",
            ),
        ]
    )


def _conditions(doc: Document) -> None:
    """(diameters:restrictions), the cycle condition, (deltat:interval), (dmax:interval)."""
    paragraph(
        doc, "Let λ(i) ∈ (0, 1), T = ℓ Δt and Δt < τ. If for every agent i and every edge (j, i):"
    )
    doc.equation(
        r"d_{\max}(j) \le \mu(j,i)\, d_{\max}(i)",
        "d_max (j) <= mu(j,i) thin d_max (i)",
        "diameters:restrictions",
    )
    doc.equation(
        r"\prod_{(j,i) \in C} \mu(j,i) \ge 1 \text{ for every cycle } C",
        'product_((j,i) in C) mu(j,i) >= 1 "  for every cycle " C',
        "diameters:restrictions:consistency",
    )
    doc.equation(
        r"0 < \Delta t < \frac{(1-\lambda(i))\, v_{\max}(i)}"
        r"{L_1(i)\, \mathbf{M}(i) + L_2(i)\, \lambda(i)\, v_{\max}(i)}",
        "0 < Delta t < ((1 - lambda(i)) v_max (i)) / "
        "(L_1 (i) bold(M)(i) + L_2 (i) lambda(i) v_max (i))",
        "deltat:interval",
    )
    doc.equation(
        r"0 < d_{\max}(i) < \min\{B_1(i), B_2(i)\}",
        "0 < d_max (i) < min{B_1 (i), B_2 (i)}",
        "dmax:interval",
    )
    paragraph(doc, "where")
    doc.equation(
        r"B_1(i) = \frac{2(1-\lambda(i))\, v_{\max}(i)\, \Delta t}"
        r"{1 + (L_1(i)\, \boldsymbol{\mu}(i) + L_2(i))\, \Delta t}",
        "B_1 (i) = (2 (1 - lambda(i)) v_max (i) Delta t) / "
        "(1 + (L_1 (i) bold(mu)(i) + L_2 (i)) Delta t)",
    )
    doc.equation(
        r"B_2(i) = \frac{2(1-\lambda(i))\, v_{\max}(i)\, \Delta t - 2(L_1(i)\, \mathbf{M}(i) + "
        r"L_2(i)\, \lambda(i)\, v_{\max}(i))\, \Delta t^2}{1 + L_1(i)\, \boldsymbol{\mu}(i)\, "
        r"\Delta t}",
        "B_2 (i) = (2 (1 - lambda(i)) v_max (i) Delta t - 2 (L_1 (i) bold(M)(i) + "
        "L_2 (i) lambda(i) v_max (i)) Delta t^2) / (1 + L_1 (i) bold(mu)(i) Delta t)",
    )


def _conclusion(doc: Document) -> None:
    """What the conditions give: the well-posed transitions."""
    paragraph(
        doc,
        "then the space-time discretization with cells of diameter at most d_max(i) and time "
        "step Δt is well posed, and from every cell configuration agent i can move in one "
        "step to every cell that meets the ball ",
        Math(r"B(\chi_i(\Delta t); r_i)", "B(chi_i (Delta t); r_i)"),
        " with ",
        Math(r"r_i = \lambda(i)\, \Delta t\, v_{\max}(i)", "r_i = lambda(i) Delta t v_max (i)"),
        " (eq. 5.8, the well-posed transitions). (B₁ uses the bold μ(i), as the paper's proof "
        "does; its "
        "statement prints a plain μ.)",
    )
