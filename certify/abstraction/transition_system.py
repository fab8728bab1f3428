"""The transition systems of a certificate: cells, lazy post sets, the product operator.

docs/theory.md, "The transition system": agent i's states are the cells of a decomposition S_i
of R_i([0,T]) (see :mod:`certify.abstraction.cells`); under a cell configuration (the cells
of i and of its ordered neighbours) agent i can move in one step dt to every cell that
meets the ball B(chi_i(dt); r_i), where chi_i solves d chi/dt = f_i(chi, x_{l_j,G}) from x_{l_i,G}
(reference:trajectory), (planning:condition).

chi_i(dt) is enclosed in a box by validated integration
(:func:`certify.abstraction.flows.enclose_flow`); with c the box centre and w an upper
bound of its half-diagonal, every cell that meets B(c; r_i - w) meets B(chi_i(dt); r_i)
for the true chi_i(dt), so the post set returned is
guaranteed.

The abstraction is built from the certificate alone; it does not re-check it (that is
``certify check``), so a tampered certificate gives a tampered abstraction, which the
closed-loop simulation then exposes.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from fractions import Fraction
from typing import Any

import numpy as np

from certify.abstraction.cells import Cell, CellDecomposition
from certify.abstraction.flows import AgentFlows, enclose_flow
from certify.certificate.record import CertificateRecord, read_certificate
from certify.cluster import Executor, InProcess, tune_worker_memory
from certify.errors import CertificateFieldError
from certify.numbers import binary64_enclosure
from dynamics import Network

__all__ = ["Abstraction", "AbstractionError"]

Point = tuple[Fraction, ...]
Configuration = tuple[Cell, ...]


#: Agents enumerated per executor task by ``to_json(explicit=True)``.
AGENTS_PER_TASK = 16


def _explicit_agents(ab: Abstraction, task: tuple[int, int, int]) -> list[dict[str, Any]]:
    first, stop, limit = task
    return [ab.agent_json(i, True, limit) for i in range(first, stop)]


class AbstractionError(ValueError):
    """The certificate cannot be turned into an abstraction (a field is missing or wrong)."""


def midpoints(network: Network) -> dict[str, Fraction]:
    """The midpoint of every parameter range of ``network`` (its nominal plant)."""
    return {k: (lo + hi) / 2 for k, (lo, hi) in network.ranges.items()}


def realise_network(family: Network, values: Mapping[str, Fraction]) -> Network:
    """``family`` at parameter point ``values``, which may lie outside its ranges."""
    if not family.ranges:
        if values:
            family.realised(values)  # names no range: raises, naming the parameter
        return family
    return family.realised(values, inside=False)


@dataclass
class Abstraction:
    """Cell decompositions, reference points and lazy post sets of every agent.

    Attributes
    ----------
    network
        The plant: the network of the certificate's embedded spec, with each uncertain
        parameter fixed at its realised value (the controller knows its own plant after
        calibration, so the feedback law and the post sets use the same values).
    family
        The network as certified, with its parameter ranges (equal to ``network`` when
        every parameter is a number).
    parameters
        The realised values of the family's uncertain parameters (empty without ranges).
    dt
        The time step.
    lam, d_max, r
        Per agent: lambda(i), d_max(i) and r_i = lambda(i) dt v_max(i).
    cells
        Per agent: its :class:`~certify.abstraction.cells.CellDecomposition`.
    """

    network: Network
    dt: Fraction
    lam: tuple[Fraction, ...]
    d_max: tuple[Fraction, ...]
    r: tuple[Fraction, ...]
    cells: tuple[CellDecomposition, ...]
    flows: AgentFlows = field(repr=False)
    enclosure_steps: int = 128
    verdict: str = ""
    _refs: list[dict[Cell, Point]] = field(default_factory=list, repr=False)
    family: Network | None = field(default=None, repr=False)
    parameters: Mapping[str, Fraction] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.family is None:
            self.family = self.network

    @property
    def certified_network(self) -> Network:
        """The network with its ranges (:attr:`family`)."""
        assert self.family is not None  # noqa: S101 - set in __post_init__
        return self.family

    def realised(self, values: Mapping[str, Fraction]) -> Abstraction:
        """The same discretization driving the plant at parameter point ``values``.

        Values outside the certified ranges are allowed (a test of what happens when the
        plant is not in the certified family); the cells and reference points are shared.

        Raises
        ------
        dynamics.ModelError
            For a name that is not an uncertain parameter, or a missing value.
        """
        family = self.certified_network
        plant = realise_network(family, values)
        return replace(
            self, network=plant, flows=AgentFlows(plant), parameters=dict(values), _refs=self._refs
        )

    def with_plant(self, plant: Network) -> Abstraction:
        """The same discretization driving another plant with the same agents and graph.

        Raises
        ------
        AbstractionError
            When ``plant`` differs in its state, agents, neighbours or input bounds.
        """
        own = self.certified_network
        if plant.state != own.state or plant.names != own.names:
            raise AbstractionError(
                "The plant's state or agents differ from the certificate's spec "
                f"(state {list(plant.state)}, {len(plant)} agents)."
            )
        for a, b in zip(plant.agents, own.agents, strict=True):
            if a.neighbors != b.neighbors or a.v_max != b.v_max:
                raise AbstractionError(
                    f"Agent {a.name!r} of the plant has other neighbours or another v_max than "
                    "in the certificate's spec."
                )
        base = replace(self, network=plant, family=plant, parameters={})
        return (
            base.realised(midpoints(plant))
            if plant.ranges
            else replace(base, flows=AgentFlows(plant))
        )

    def __getstate__(self) -> dict[str, object]:
        # Sent to worker processes without its compiled flows and cached reference points:
        # both are rebuilt there on demand.
        skip = ("flows", "_refs", "_simulation_boxes", "_realised")
        return {k: v for k, v in self.__dict__.items() if k not in skip}

    def __setstate__(self, state: dict[str, Any]) -> None:
        tune_worker_memory()
        self.__dict__.update(state)
        self.flows = AgentFlows(self.network)
        self.__dict__.pop("_realised", None)
        self._refs = [{} for _ in self.network.agents]

    @classmethod
    def from_certificate(
        cls,
        cert: Mapping[str, Any] | CertificateRecord,
        parameters: Mapping[str, Fraction] | None = None,
    ) -> Abstraction:
        """Build the abstraction that ``cert`` (a certificate or its record) describes.

        With parameter ranges, the plant is realised at ``parameters`` (default: the
        midpoint of every range).

        Raises
        ------
        AbstractionError
            When a field the abstraction needs is missing or malformed.
        """
        try:
            record = cert if isinstance(cert, CertificateRecord) else read_certificate(cert)
            network = record.network()
        except CertificateFieldError as exc:
            raise AbstractionError(f"The certificate cannot be read: {exc}") from None
        if len(record.agents) != len(network.agents):
            raise AbstractionError(
                f"The certificate lists {len(record.agents)} agents; its spec has "
                f"{len(network.agents)}."
            )
        dt, T = record.dt, network.T
        lam, d_max, r, cells = [], [], [], []
        for k, (agent, rec) in enumerate(zip(network.agents, record.agents, strict=True)):
            if rec.name != agent.name:
                raise AbstractionError(
                    f"certificate field agents[{k}].name: expected {agent.name!r}."
                )
            inner = rec.radius_at(T - dt, T)
            lam.append(rec.lam)
            d_max.append(rec.d_max_exact)
            r.append(rec.lam * agent.v_max * dt)
            cells.append(
                CellDecomposition(
                    rec.reach_center, rec.reach_radius, min(inner, rec.reach_radius), d_max[-1]
                )
            )
        out = cls(
            network,
            dt,
            tuple(lam),
            tuple(d_max),
            tuple(r),
            tuple(cells),
            AgentFlows(network) if not network.ranges else None,  # type: ignore[arg-type]
            verdict=record.verdict,
            _refs=[{} for _ in network.agents],
        )
        if network.ranges:
            return out.realised(parameters if parameters is not None else midpoints(network))
        if parameters:
            network.realised(parameters)  # names no range: raises, naming the parameter
        return out

    # -- cells -----------------------------------------------------------------------------

    def index(self, agent: str | int) -> int:
        """Agent index from a name or index."""
        return agent if isinstance(agent, int) else self.network.index(agent)

    def reference(self, agent: str | int, cell: Cell) -> Point:
        """x_{l,G} of ``cell`` of ``agent`` (cached)."""
        i = self.index(agent)
        cache = self._refs[i]
        if cell not in cache:
            cache[cell] = self.cells[i].reference(cell)
        return cache[cell]

    def configuration_agents(self, agent: str | int) -> list[int]:
        """The agents whose cells form agent's configuration: itself, then its neighbours."""
        return self.flows.blocks[self.index(agent)]

    # -- post ------------------------------------------------------------------------------

    def reference_enclosure(
        self, agent: str | int, configurations: Sequence[Configuration]
    ) -> tuple[np.ndarray, np.ndarray]:
        """Boxes (B, n) enclosing chi_i(dt) for a batch of configurations of ``agent``."""
        i = self.index(agent)
        blocks = self.configuration_agents(i)
        boxes = [
            [self.reference_box(j, cell) for j, cell in zip(blocks, config, strict=True)]
            for config in configurations
        ]
        lo = np.array([[x for box in row for x in box[0]] for row in boxes])
        hi = np.array([[x for box in row for x in box[1]] for row in boxes])
        n = self.network.n
        return enclose_flow(
            self.flows.program(i),
            lo[:, :n],
            hi[:, :n],
            lo[:, n:],
            hi[:, n:],
            self.dt,
            self.enclosure_steps,
        )

    def reference_box(self, agent: str | int, cell: Cell) -> tuple[list[float], list[float]]:
        """The reference point of ``cell`` as a binary64 box [lo, hi] (outward rounded)."""
        bounds = [binary64_enclosure(x) for x in self.reference(agent, cell)]
        return [lo for lo, _ in bounds], [hi for _, hi in bounds]

    def enclose_all(self, ref_lo: np.ndarray, ref_hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Enclosures of chi_i(dt) of every agent at once, for S configurations of the network.

        ``ref_lo``, ``ref_hi`` (S, N, n) bound every agent's reference point in each of the
        S product states; agents that share a canonical f are enclosed in one vectorised
        call. Returns boxes (S, N, n).
        """
        S, _, n = ref_lo.shape
        lo_out = np.empty_like(ref_lo)
        hi_out = np.empty_like(ref_hi)
        for g in self.flows.groups:
            idx = np.array(g.agents)
            blocks = np.array([self.flows.blocks[i] for i in g.agents])
            nb = blocks[:, 1:]
            x_lo = ref_lo[:, idx].reshape(-1, n)
            x_hi = ref_hi[:, idx].reshape(-1, n)
            y_lo = ref_lo[:, nb].reshape(S * len(idx), -1)
            y_hi = ref_hi[:, nb].reshape(S * len(idx), -1)
            lo, hi = enclose_flow(
                g.flow_program(), x_lo, x_hi, y_lo, y_hi, self.dt, self.enclosure_steps
            )
            lo_out[:, idx] = lo.reshape(S, len(idx), n)
            hi_out[:, idx] = hi.reshape(S, len(idx), n)
        return lo_out, hi_out

    def target_ball(
        self, agent: str | int, lo: np.ndarray, hi: np.ndarray
    ) -> tuple[Point, Fraction]:
        """Centre and radius r_i - w of the guaranteed ball for one enclosure box."""
        i = self.index(agent)
        center = tuple((Fraction(a) + Fraction(b)) / 2 for a, b in zip(lo, hi, strict=True))
        half2 = sum(((Fraction(b) - Fraction(a)) / 2) ** 2 for a, b in zip(lo, hi, strict=True))
        w = Fraction(math.nextafter(math.sqrt(float(half2)), math.inf))
        while w * w < half2:
            w = Fraction(math.nextafter(float(w), math.inf))
        return center, self.r[i] - w

    def post(self, agent: str | int, configuration: Configuration) -> list[Cell]:
        """The cells agent can move to in one step under ``configuration`` (guaranteed).

        ``configuration`` is the cell of the agent followed by the cells of its neighbours
        in their order (:meth:`configuration_agents`).
        """
        i = self.index(agent)
        if len(configuration) != len(self.configuration_agents(i)):
            raise ValueError(
                f"A configuration of {self.network.agents[i].name} has "
                f"{len(self.configuration_agents(i))} cells, got {len(configuration)}."
            )
        lo, hi = self.reference_enclosure(i, [configuration])
        center, radius = self.target_ball(i, lo[0], hi[0])
        return self.cells[i].cells_meeting_ball(center, radius)

    # -- explicit systems and the product operator ----------------------------------------

    def explicit_transitions(
        self, agent: str | int, limit: int = 100_000
    ) -> dict[Configuration, list[Cell]]:
        """TS_i in full: every configuration (own cell in R_i([0,T-dt])) and its post set.

        Raises
        ------
        ValueError
            When there are more than ``limit`` configurations.
        """
        i = self.index(agent)
        blocks = self.configuration_agents(i)
        own = [c for c in self.cells[i].cells() if c.layer == 0]
        others = [self.cells[j].cells() for j in blocks[1:]]
        total = len(own) * math.prod(len(o) for o in others)
        if total > limit:
            raise ValueError(
                f"TS of {self.network.agents[i].name} has {total} configurations, above the "
                f"limit {limit}; use post() lazily."
            )
        configs = [(a, *rest) for a in own for rest in itertools.product(*others)]
        out: dict[Configuration, list[Cell]] = {}
        for start in range(0, len(configs), 4096):
            chunk = configs[start : start + 4096]
            lo, hi = self.reference_enclosure(i, chunk)
            for config, a, b in zip(chunk, lo, hi, strict=True):
                center, radius = self.target_ball(i, a, b)
                out[config] = self.cells[i].cells_meeting_ball(center, radius)
        return out

    def product_post(self, states: Iterable[tuple[Cell, ...]]) -> set[tuple[Cell, ...]]:
        """The Post operator P of the product system (post:operator:def) on a set of states.

        A product state is one cell per agent; its successors combine, for every agent, a
        cell of its post set under the configuration the state induces. States with an
        agent outside R_i([0,T-dt]) have no successors.
        """
        out: set[tuple[Cell, ...]] = set()
        for state in states:
            if any(c.layer != 0 for c in state):
                continue
            options = []
            for i in range(len(self.network.agents)):
                config = tuple(state[j] for j in self.configuration_agents(i))
                options.append(self.post(i, config))
            out.update(itertools.product(*options))
        return out

    def reachable(
        self, initial: Iterable[tuple[Cell, ...]], steps: int, limit: int = 100_000
    ) -> list[set[tuple[Cell, ...]]]:
        """P^m(Q_0) for m = 0..steps (small networks; stops when a set exceeds ``limit``)."""
        sets = [set(initial)]
        for _ in range(steps):
            nxt = self.product_post(sets[-1])
            if len(nxt) > limit:
                raise ValueError(f"P^m(Q_0) has more than {limit} states.")
            sets.append(nxt)
        return sets

    def initial_state(self) -> tuple[Cell, ...]:
        """The product state of the cells containing every agent's x0.

        With uncertain initial states (x0_radius > 0) x0 is the centre of the agent's ball
        of initial states, so this is one initial product state, not all of them.
        """
        return tuple(d.locate(a.x0) for d, a in zip(self.cells, self.network.agents, strict=True))

    # -- export ----------------------------------------------------------------------------

    def agent_json(self, i: int, explicit: bool = False, limit: int = 100_000) -> dict[str, Any]:
        """Agent ``i``'s entry of :meth:`to_json`."""
        a, d = self.network.agents[i], self.cells[i]
        rec: dict[str, Any] = {
            "name": a.name,
            "grid": {
                "kind": "two-layer-cubes",
                "center": [str(x) for x in d.center],
                "h": str(d.h),
                "outer_radius": str(d.outer),
                "inner_radius": str(d.inner),
            },
            "d_max": str(self.d_max[i]),
            "r": str(self.r[i]),
            "cell_count_estimate": d.count_estimate(),
        }
        if not explicit:
            return rec
        rec["cells"] = [
            {
                "key": c.key(),
                "lo": [float(x) for x in d.box(c)[0]],
                "hi": [float(x) for x in d.box(c)[1]],
                "reference": [float(x) for x in self.reference(i, c)],
                "inside_T_minus_dt": c.layer == 0,
            }
            for c in d.cells()
        ]
        try:
            ts = self.explicit_transitions(i, limit)
        except ValueError:
            rec["transitions"] = None
        else:
            rec["transitions"] = [
                {"configuration": [c.key() for c in k], "post": [c.key() for c in v]}
                for k, v in ts.items()
            ]
        return rec

    def to_json(
        self, explicit: bool = False, limit: int = 100_000, executor: Executor | None = None
    ) -> dict[str, Any]:
        """The abstraction as JSON data.

        The compact form (always present) gives each agent's grid: centre, side h, radii,
        d_max and r, from which every cell, reference point and post set can be recomputed
        (see the module docstring of :mod:`certify.abstraction.cells`). ``explicit`` adds every cell
        with its box and reference point and, when the configurations number at most
        ``limit``, every transition; the agents are then enumerated in batches of
        AGENTS_PER_TASK on ``executor`` (default: this process).
        """
        count = len(self.network.agents)
        if not explicit:
            agents = [self.agent_json(i, False, limit) for i in range(count)]
        else:
            tasks = [
                (k, min(k + AGENTS_PER_TASK, count), limit)
                for k in range(0, count, AGENTS_PER_TASK)
            ]
            agents = []
            for part in (executor or InProcess()).map(_explicit_agents, self, tasks):
                agents.extend(part)
        return {
            "format": "certify-abstraction/1",
            "network": self.network.name,
            "dt": str(self.dt),
            "agents": agents,
        }
