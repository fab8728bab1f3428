"""A network of interacting agents over one horizon: the paper's setting, validated."""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field, replace
from fractions import Fraction
from functools import cached_property
from types import MappingProxyType
from typing import Any

import sympy

from dynamics.agent import Agent, check_identifier, check_name
from dynamics.coupling import ExplicitDynamics, PairwiseCoupling
from dynamics.domain import DomainCondition
from dynamics.errors import ModelError
from dynamics.expressions import FUNCTIONS
from dynamics.numbers import is_list_like, to_exact
from dynamics.symbols import TEMPLATE_NEIGHBOR, symbol, symbol_name

__all__ = ["DEFAULT_LAMBDA", "Network", "check_state"]

#: lambda(i) of an agent when neither it nor the network sets one.
DEFAULT_LAMBDA = Fraction(1, 2)


def check_state(state: object) -> tuple[str, ...]:
    """Validate the component names of the state and return them as a tuple."""
    if not is_list_like(state):
        raise ModelError("state", f"expected a list of component names, got {state!r}.")
    names: tuple[str, ...] = tuple(state)  # type: ignore[arg-type]
    if not names:
        raise ModelError("state", "the state must have at least one component (n >= 1).")
    for k, c in enumerate(names):
        check_identifier(c, f"state[{k}]", "component name")
        if c in FUNCTIONS:
            raise ModelError(f"state[{k}]", f"the component name {c!r} is a function name.")
    if len(set(names)) != len(names):
        raise ModelError("state", f"component names must be unique, got {list(names)}.")
    return names


def _check_parameter_name(key: str, where: str, state: tuple[str, ...]) -> None:
    """A parameter name is an identifier that is neither a function nor a component."""
    check_identifier(key, where, "parameter name")
    if key in FUNCTIONS or key in state:
        raise ModelError(
            where,
            f"the parameter name {key!r} is already a "
            f"{'function' if key in FUNCTIONS else 'state component'}.",
        )


@dataclass(frozen=True)
class Network:
    """N agents with common state dimension n, a horizon [0, T] and a duration tau.

    Parameters
    ----------
    name
        Identifier of the network.
    state
        Component names; n = len(state) >= 1.
    agents
        The agents, in order. Each neighbour name must be an agent of the network.
    T
        Horizon T > 0.
    tau
        Technical duration with 0 < tau < T (reachset:includedin:sigma:inflated).
    parameters
        Named constants (exact), already substituted into every f_i; kept for reference.
    ranges
        Uncertain parameters: name -> (lo, hi), exact with lo <= hi. Their symbols stay in
        the f_i that use them, and every bound is a supremum over the states' sets and over
        the box P of these ranges as well.
    lam
        Default lambda(i) in (0, 1) for agents that do not set their own; ``None`` leaves it
        to the design stage.
    coupling
        The network's pairwise-coupling template, if any agent uses one.

    Raises
    ------
    ModelError
        With ``field`` a path in the spec schema (``agents[2].neighbors[0]``, ``horizon.tau``).
    """

    name: str
    state: tuple[str, ...]
    agents: tuple[Agent, ...]
    T: Fraction
    tau: Fraction
    parameters: Mapping[str, Fraction] = field(default_factory=dict)
    lam: Fraction | None = None
    coupling: PairwiseCoupling | None = None
    ranges: Mapping[str, tuple[Fraction, Fraction]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        check_name(self.name, "name", "network name")
        state = check_state(self.state)
        object.__setattr__(self, "state", state)
        self._check_horizon()
        self._check_parameters(state)
        if self.lam is not None:
            lam = to_exact(self.lam, "design.lambda")
            if not 0 < lam < 1:
                raise ModelError(
                    "design.lambda", f"must satisfy 0 < lambda < 1, got {float(lam):g}."
                )
            object.__setattr__(self, "lam", lam)
        self._check_agents(state)

    def _check_horizon(self) -> None:
        T = to_exact(self.T, "horizon.T")
        if T <= 0:
            raise ModelError("horizon.T", f"must be positive, got {float(T):g}.")
        tau = to_exact(self.tau, "horizon.tau")
        if not 0 < tau < T:
            raise ModelError(
                "horizon.tau",
                f"must satisfy 0 < tau < T, got tau = {float(tau):g} and T = {float(T):g}.",
            )
        object.__setattr__(self, "T", T)
        object.__setattr__(self, "tau", tau)

    def _check_parameters(self, state: tuple[str, ...]) -> None:
        if not isinstance(self.parameters, Mapping):
            raise ModelError("parameters", "expected a mapping from names to numbers.")
        params: dict[str, Fraction] = {}
        for key, value in self.parameters.items():
            where = f"parameters.{key}"
            _check_parameter_name(key, where, state)
            params[key] = to_exact(value, where)
        object.__setattr__(self, "parameters", MappingProxyType(params))
        if not isinstance(self.ranges, Mapping):
            raise ModelError("parameters", "expected a mapping from names to ranges (lo, hi).")
        ranges: dict[str, tuple[Fraction, Fraction]] = {}
        for key, pair in self.ranges.items():
            where = f"parameters.{key}"
            _check_parameter_name(key, where, state)
            if key in params:
                raise ModelError(where, f"the parameter {key!r} is both a number and a range.")
            items: tuple[object, ...] = tuple(pair) if is_list_like(pair) else ()
            if len(items) != 2:
                raise ModelError(where, f"expected a range (lo, hi), got {pair!r}.")
            lo, hi = to_exact(items[0], f"{where}.lo"), to_exact(items[1], f"{where}.hi")
            if lo > hi:
                raise ModelError(
                    where, f"the range has lo = {float(lo):g} > hi = {float(hi):g}; swap them."
                )
            ranges[key] = (lo, hi)
        object.__setattr__(self, "ranges", MappingProxyType(dict(sorted(ranges.items()))))

    def _check_agents(self, state: tuple[str, ...]) -> None:
        if not is_list_like(self.agents):
            raise ModelError("agents", "expected a list of agents.")
        agents = tuple(self.agents)
        if not agents:
            raise ModelError("agents", "the network has no agents; give at least one.")
        index: dict[str, int] = {}
        for k, agent in enumerate(agents):
            if not isinstance(agent, Agent):
                raise ModelError(f"agents[{k}]", f"expected an Agent, got {type(agent).__name__}.")
            if agent.name in index:
                raise ModelError(
                    f"agents[{k}].name",
                    f"agent name {agent.name!r} is already used by agents[{index[agent.name]}].",
                )
            if agent.state != state:
                raise ModelError(
                    f"agents[{k}]",
                    f"agent {agent.name!r} has state {list(agent.state)} but the "
                    f"network's is {list(state)}.",
                )
            index[agent.name] = k
        self._check_symbol_names(state, index)
        used: set[str] = set()
        for k, agent in enumerate(agents):
            for m, j in enumerate(agent.neighbors):
                if j not in index:
                    raise ModelError(f"agents[{k}].neighbors[{m}]", f"{j!r} is not an agent.")
            for name in agent.parameter_names:
                if name not in self.ranges:
                    raise ModelError(
                        f"agents[{k}]",
                        f"agent {agent.name!r} uses the uncertain parameter {name!r}, which has "
                        "no range in the network's parameters.",
                    )
                used.add(name)
        for name in self.ranges:
            if name not in used:
                raise ModelError(
                    f"parameters.{name}",
                    f"a range is given for {name!r}, but no f, template or domain uses it; "
                    "remove it or write it as a number.",
                )
        object.__setattr__(self, "agents", agents)

    def _check_symbol_names(self, state: tuple[str, ...], index: Mapping[str, int]) -> None:
        """Own, neighbour and parameter names must never denote the same symbol."""
        spelled: dict[str, str] = {}
        for k, a in enumerate(index):
            other = spelled.setdefault(symbol_name(a), a)
            if other != a:
                raise ModelError(
                    f"agents[{k}].name",
                    f"the agents {other!r} and {a!r} are both spelled {symbol_name(a)!r} in "
                    "the symbols of f (each character other than letters, digits and _ "
                    "becomes _); rename one of them.",
                )
        foreign = {f"{c}_{symbol_name(a)}": a for a in [*index, TEMPLATE_NEIGHBOR] for c in state}
        for k, c in enumerate(state):
            if c in foreign:
                raise ModelError(
                    f"state[{k}]",
                    f"the component name {c!r} clashes with the component "
                    f"{c!r} of agent {foreign[c]!r}; rename one of them.",
                )
        for key in [*self.parameters, *self.ranges]:
            if key in foreign:
                raise ModelError(
                    f"parameters.{key}",
                    f"the parameter name {key!r} is also the name of a "
                    f"component of agent {foreign[key]!r}; rename the parameter.",
                )

    # -- access -------------------------------------------------------------------------

    @property
    def n(self) -> int:
        """State dimension, common to all agents."""
        return len(self.state)

    def __getstate__(self) -> dict[str, object]:
        # Pickled (for worker processes) as its fields only: the cached index and graph are
        # rebuilt on demand, and the read-only parameter view is not picklable.
        state = {f: getattr(self, f) for f in self.__dataclass_fields__}
        state["parameters"] = dict(self.parameters)
        state["ranges"] = dict(self.ranges)
        return state

    def __setstate__(self, state: dict[str, object]) -> None:
        for key, value in state.items():
            object.__setattr__(self, key, value)
        object.__setattr__(self, "parameters", MappingProxyType(dict(self.parameters)))
        object.__setattr__(self, "ranges", MappingProxyType(dict(self.ranges)))

    def __len__(self) -> int:
        return len(self.agents)

    def __iter__(self) -> Iterator[Agent]:
        return iter(self.agents)

    @cached_property
    def _index(self) -> Mapping[str, int]:
        return MappingProxyType({a.name: k for k, a in enumerate(self.agents)})

    def index(self, name: str) -> int:
        """Position of agent ``name`` in :attr:`agents`."""
        try:
            return self._index[name]
        except KeyError:
            raise KeyError(f"{name!r} is not an agent of network {self.name!r}.") from None

    def agent(self, name: str) -> Agent:
        """The agent called ``name``."""
        return self.agents[self.index(name)]

    @property
    def names(self) -> tuple[str, ...]:
        """Agent names in order."""
        return tuple(a.name for a in self.agents)

    def realised(self, values: Mapping[str, Fraction], inside: bool = True) -> Network:
        """The network with each uncertain parameter fixed to its value in ``values``.

        Every range must be given a value (inside it, unless ``inside`` is false: a plant
        outside the certified family); the result has no ranges, and its f_i are those of
        the family at that parameter point.

        Raises
        ------
        ModelError
            Naming ``parameters.<name>`` for a missing, unknown or out-of-range value.
        """
        fixed: dict[str, Fraction] = {}
        for key, value in values.items():
            if key not in self.ranges:
                known = ", ".join(self.ranges) or "none"
                raise ModelError(
                    f"parameters.{key}",
                    f"{key!r} is not an uncertain parameter of network {self.name!r} "
                    f"(uncertain: {known}).",
                )
            exact = to_exact(value, f"parameters.{key}")
            lo, hi = self.ranges[key]
            if inside and not lo <= exact <= hi:
                raise ModelError(
                    f"parameters.{key}",
                    f"the value {float(exact):g} is outside the range "
                    f"[{float(lo):g}, {float(hi):g}].",
                )
            fixed[key] = exact
        for key in self.ranges:
            if key not in fixed:
                raise ModelError(f"parameters.{key}", f"no value is given for {key!r}.")
        return _realise(self, fixed)

    def lambda_of(self, agent: Agent | str) -> Fraction | None:
        """lambda(i): the agent's own value, else the network default (``None`` if neither)."""
        a = self.agent(agent) if isinstance(agent, str) else agent
        return a.lam if a.lam is not None else self.lam

    def lambda_used(self, agent: Agent | str) -> Fraction:
        """The lambda(i) a design uses: :meth:`lambda_of`, else :data:`DEFAULT_LAMBDA`."""
        lam = self.lambda_of(agent)
        return DEFAULT_LAMBDA if lam is None else lam

    @cached_property
    def graph(self) -> Any:
        """The communication graph: edge (j, i) when j is a neighbour of i (i reads j).

        The graph is frozen; nodes are agent names in order, and each edge (j, i) carries
        ``position``, the index of j in i's ordered neighbour list (a ``networkx.DiGraph``).
        """
        import networkx as nx  # loaded on first use: a quarter of a second at start-up

        g = nx.DiGraph(name=self.name)
        g.add_nodes_from(self.names)
        for agent in self.agents:
            for position, j in enumerate(agent.neighbors):
                g.add_edge(j, agent.name, position=position)
        return nx.freeze(g)

    @property
    def edges(self) -> list[tuple[str, str]]:
        """All edges (j, i) of the communication graph, grouped by the reading agent i."""
        return [(j, a.name) for a in self.agents for j in a.neighbors]


def _substituted(
    conditions: tuple[DomainCondition, ...], mapping: dict[sympy.Symbol, sympy.Expr]
) -> list[DomainCondition]:
    return [c.xreplace(mapping) for c in conditions]


def _realise(network: Network, fixed: Mapping[str, Fraction]) -> Network:
    """``network`` with the uncertain parameters replaced by the exact values ``fixed``."""
    mapping: dict[sympy.Symbol, sympy.Expr] = {
        symbol(k): sympy.Rational(v.numerator, v.denominator) for k, v in fixed.items()
    }
    templates: dict[int, PairwiseCoupling] = {}

    def template(c: PairwiseCoupling) -> PairwiseCoupling:
        if id(c) not in templates:
            templates[id(c)] = PairwiseCoupling(
                c.state,
                c.pair.xreplace(mapping),
                c.self_term.xreplace(mapping),
                _substituted(c.domain, mapping),
            )
        return templates[id(c)]

    agents = []
    for agent in network.agents:
        dyn = agent.dynamics
        if isinstance(dyn, PairwiseCoupling):
            new_dyn: ExplicitDynamics | PairwiseCoupling = template(dyn)
        else:
            new_dyn = ExplicitDynamics(dyn.f.xreplace(mapping), _substituted(dyn.domain, mapping))
        agents.append(replace(agent, dynamics=new_dyn, parameters=()))
    return Network(
        name=network.name,
        state=network.state,
        agents=tuple(agents),
        T=network.T,
        tau=network.tau,
        parameters={**network.parameters, **fixed},
        lam=network.lam,
        coupling=None if network.coupling is None else template(network.coupling),
    )
