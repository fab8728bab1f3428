"""One agent of the network: its state, initial condition(s), input bound and drift f_i."""

from __future__ import annotations

import keyword
from dataclasses import dataclass
from fractions import Fraction
from functools import cached_property

import sympy

from dynamics.coupling import Dynamics, ExplicitDynamics, PairwiseCoupling, _check_symbols
from dynamics.domain import DomainCondition, merge_conditions
from dynamics.errors import ModelError
from dynamics.numbers import format_exact, is_list_like, to_exact
from dynamics.symbols import neighbor_symbols, own_symbols, symbol

__all__ = ["Agent", "check_identifier", "check_name"]


def check_identifier(name: object, field: str, what: str) -> str:
    """Return ``name`` if it is a valid identifier for ``what``, else raise ModelError."""
    if not isinstance(name, str):
        raise ModelError(field, f"the {what} must be a string, got {type(name).__name__} {name!r}.")
    if not name.isidentifier() or not name.isascii() or keyword.iskeyword(name):
        raise ModelError(field, f"the {what} {name!r} is not an identifier (letters, digits, _).")
    if name.startswith("_"):
        raise ModelError(field, f"the {what} {name!r} must not start with an underscore.")
    if len(name) > 64:
        raise ModelError(field, f"the {what} {name!r} is longer than 64 characters.")
    return name


def check_name(name: object, field: str, what: str) -> str:
    """Return ``name`` if it can name an agent or a network: printable text of 1 to 64
    characters without leading or trailing spaces; else raise ModelError."""
    if not isinstance(name, str):
        raise ModelError(field, f"the {what} must be a string, got {type(name).__name__} {name!r}.")
    if not name or not name.isprintable() or name != name.strip():
        raise ModelError(
            field,
            f"the {what} {name!r} must be printable text without leading or trailing spaces.",
        )
    if len(name) > 64:
        raise ModelError(field, f"the {what} {name!r} is longer than 64 characters.")
    return name


@dataclass(frozen=True)
class Agent:
    """Agent i of (single:integrator): dx_i/dt = f_i(x_i, x_j(i)) + v_i, |v_i| <= v_max(i).

    Parameters
    ----------
    name
        Identifier, unique in the network.
    state
        Component names, shared by all agents of a network.
    x0
        The initial state X_i0, one exact number per component.
    v_max
        The input bound v_max(i) > 0 of (input:bound).
    neighbors
        Ordered neighbour names j_1..j_{N_i}; the agent reads their states.
    dynamics
        f_i, explicit or as a pairwise-coupling template.
    lam
        Optional lambda(i) in (0, 1) of Theorem discretizations:for:planning; ``None`` uses
        the network's default.
    parameters
        Names of the network's uncertain parameters (ranges) that an explicit f_i may use;
        their symbols stay in f_i. A template's own list applies to template agents.
    x0_radius
        Radius of the set of initial states: the agent starts anywhere in the closed ball
        B(X_i0; x0_radius), and a certificate holds for every such start. An exact number
        >= 0; 0 (the default) is the single initial state X_i0.

    Raises
    ------
    ModelError
        When any field violates the setting; ``field`` names it (``v_max``, ``f[1]``).
    """

    name: str
    state: tuple[str, ...]
    x0: tuple[Fraction, ...]
    v_max: Fraction
    neighbors: tuple[str, ...]
    dynamics: Dynamics
    lam: Fraction | None = None
    parameters: tuple[str, ...] = ()
    x0_radius: Fraction = Fraction(0)

    def __post_init__(self) -> None:
        check_name(self.name, "name", "agent name")
        state = tuple(self.state)
        if not state:
            raise ModelError("state", "the state must have at least one component.")
        object.__setattr__(self, "state", state)
        if not is_list_like(self.x0):
            raise ModelError("x0", f"expected a list of {len(state)} numbers, got {self.x0!r}.")
        if len(self.x0) != len(state):
            raise ModelError(
                "x0",
                f"has {len(self.x0)} components but the state has {len(state)} "
                f"({', '.join(state)}).",
            )
        object.__setattr__(
            self, "x0", tuple(to_exact(v, f"x0[{k}]") for k, v in enumerate(self.x0))
        )
        v_max = to_exact(self.v_max, "v_max")
        if v_max <= 0:
            raise ModelError("v_max", f"must be positive, got {float(v_max):g}.")
        object.__setattr__(self, "v_max", v_max)
        x0_radius = to_exact(self.x0_radius, "x0_radius")
        if x0_radius < 0:
            raise ModelError(
                "x0_radius",
                f"must be at least 0 (the radius of the ball of initial states), "
                f"got {format_exact(x0_radius)}.",
            )
        object.__setattr__(self, "x0_radius", x0_radius)
        if not is_list_like(self.neighbors):
            raise ModelError(
                "neighbors", f"expected a list of agent names, got {self.neighbors!r}."
            )
        neighbors = tuple(self.neighbors)
        seen: set[str] = set()
        for k, j in enumerate(neighbors):
            check_name(j, f"neighbors[{k}]", "neighbour name")
            if j == self.name:
                raise ModelError(
                    f"neighbors[{k}]", f"agent {self.name!r} lists itself as a neighbour."
                )
            if j in seen:
                raise ModelError(f"neighbors[{k}]", f"neighbour {j!r} is listed twice.")
            seen.add(j)
        object.__setattr__(self, "neighbors", neighbors)
        if self.lam is not None:
            lam = to_exact(self.lam, "lambda")
            if not 0 < lam < 1:
                raise ModelError("lambda", f"must satisfy 0 < lambda < 1, got {float(lam):g}.")
            object.__setattr__(self, "lam", lam)
        if not is_list_like(self.parameters):
            raise ModelError("parameters", f"expected a list of names, got {self.parameters!r}.")
        for k, p in enumerate(self.parameters):
            check_identifier(p, f"parameters[{k}]", "parameter name")
        object.__setattr__(self, "parameters", tuple(sorted(set(self.parameters))))
        self._check_dynamics()

    def _check_dynamics(self) -> None:
        dyn = self.dynamics
        if isinstance(dyn, PairwiseCoupling):
            if dyn.state != self.state:
                raise ModelError(
                    "coupling",
                    f"the template's state {dyn.state} differs from the agent's {self.state}.",
                )
            return
        if not isinstance(dyn, ExplicitDynamics):
            raise ModelError("f", f"expected ExplicitDynamics or PairwiseCoupling, got {dyn!r}.")
        n = len(self.state)
        if dyn.f.shape[0] != n:
            raise ModelError(
                "f",
                f"has {dyn.f.shape[0]} components but the state has {n} ({', '.join(self.state)}).",
            )
        allowed = set(self.symbols) | {symbol(p) for p in self.parameters}
        _check_symbols(dyn.f, allowed, "f")
        _check_symbols([c.expr for c in dyn.domain], allowed, "domain")

    @property
    def n(self) -> int:
        """State dimension."""
        return len(self.state)

    @property
    def own_symbols(self) -> tuple[sympy.Symbol, ...]:
        """Symbols of the agent's own components."""
        return own_symbols(self.state)

    @property
    def neighbor_symbols(self) -> tuple[tuple[sympy.Symbol, ...], ...]:
        """Symbols of each neighbour's components, in neighbour order."""
        return tuple(neighbor_symbols(self.state, j) for j in self.neighbors)

    @property
    def symbols(self) -> tuple[sympy.Symbol, ...]:
        """All symbols f_i may use: own components, then the stacked neighbour states."""
        return self.own_symbols + tuple(s for block in self.neighbor_symbols for s in block)

    @cached_property
    def parameter_names(self) -> tuple[str, ...]:
        """The uncertain parameters f_i (or its domain) uses, sorted by name.

        They are the extra variables of every bound of the agent, after the states.
        """
        if isinstance(self.dynamics, PairwiseCoupling):
            return self.dynamics.parameters
        used = set().union(*(e.free_symbols for e in self.f))
        used |= set().union(*(c.expr.free_symbols for c in self.domain))
        return tuple(p for p in self.parameters if symbol(p) in used)

    @property
    def parameter_symbols(self) -> tuple[sympy.Symbol, ...]:
        """Symbols of :attr:`parameter_names`."""
        return tuple(symbol(p) for p in self.parameter_names)

    @cached_property
    def f(self) -> sympy.ImmutableMatrix:
        """f_i as an explicit column of n SymPy expressions (expanded from a template)."""
        if isinstance(self.dynamics, PairwiseCoupling):
            return self.dynamics.expand(self.neighbors)
        return self.dynamics.f

    @cached_property
    def domain(self) -> tuple[DomainCondition, ...]:
        """Where f_i is defined: every condition of :mod:`dynamics.domain` must hold.

        The conditions of f_i as written (and of any stated ``domain``), including those of
        operations SymPy simplified away.
        """
        if isinstance(self.dynamics, PairwiseCoupling):
            return self.dynamics.expand_domain(self.neighbors)
        return merge_conditions(self.dynamics.domain)

    @property
    def uses_template(self) -> bool:
        """Whether f_i is given by a pairwise-coupling template."""
        return isinstance(self.dynamics, PairwiseCoupling)
