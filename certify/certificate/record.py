"""The typed certificate record: a validated reading of a ``certify-certificate/1`` file.

Every consumer of a certificate except the checker reads it through :func:`read_certificate`
(the reports, the transition systems, the command line), never by key: frozen dataclasses,
exact numbers where the certificate spells them exactly, condition names from
:mod:`certify.format`. The checker keeps its own minimal reader on purpose (it shares no
code with the producer). A report never recomputes bounds or designs: every number it
prints is read here, or derived from these numbers by the displayed formula.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any

from certify.errors import CertificateFieldError
from certify.format import CONDITIONS, D_MAX_B1, D_MAX_B2, DT_INTERVAL, FORMAT
from dynamics import Network, network_from_mapping

__all__ = [
    "AgentRecord",
    "BoundRecord",
    "CertificateRecord",
    "ConditionRecord",
    "FailureRecord",
    "ReachStepRecord",
    "read_certificate",
]


@dataclass(frozen=True)
class BoundRecord:
    """One bound: the rigorous ``upper``, the attained ``lower`` and their relative gap."""

    lower: float
    upper: float
    gap: float
    boxes: int
    #: Why the search stopped (``tol``, ``budget``, ``widened``; empty when not recorded).
    stopped: str = ""
    #: How the upper end is proven: ``joint`` or (L_1) ``block_rows``.
    form: str = "joint"


@dataclass(frozen=True)
class ConditionRecord:
    """One strict inequality of an agent: its right-hand side and rigorous slack."""

    name: str
    bound: float | None
    slack: float | None
    holds: bool

    @property
    def relative_slack(self) -> float | None:
        """Slack divided by the right-hand side (None when either is missing)."""
        if self.bound is None or self.slack is None or self.bound == 0:
            return None
        return self.slack / self.bound


@dataclass(frozen=True)
class ReachStepRecord:
    """One growth-ball step: the radius at its start and the proven speed bound (rate)."""

    radius_start: Fraction
    rate: Fraction


@dataclass(frozen=True)
class AgentRecord:
    """Everything the certificate states about one agent.

    ``x0_radius`` is the radius of the closed ball of initial states around ``x0`` that the
    certificate covers (0, a single initial state, when the certificate does not state it).
    """

    index: int
    name: str
    x0: tuple[Fraction, ...]
    x0_radius: Fraction
    v_max: Fraction
    lam: Fraction
    neighbors: tuple[str, ...]
    d_max: float
    r: Fraction
    reach_center: tuple[Fraction, ...]
    reach_radius: Fraction
    inflated_center: tuple[Fraction, ...]
    inflated_radius: Fraction
    reach_steps: tuple[ReachStepRecord, ...]
    M: BoundRecord
    L1: BoundRecord
    L2: BoundRecord
    M_bold: float
    mu_bold: float
    conditions: tuple[ConditionRecord, ...]
    #: d_max exactly as the certificate states it (``d_max`` is its nearest binary64).
    d_max_exact: Fraction = Fraction(0)

    @property
    def min_relative_slack(self) -> float:
        """The smallest relative slack over the agent's conditions (-inf if one is unknown)."""
        values = [c.relative_slack for c in self.conditions]
        return min((v if v is not None else -math.inf) for v in values) if values else math.inf

    def radius_at(self, t: Fraction, T: Fraction) -> Fraction:
        """r_i(t) of the growth balls, exactly (piecewise linear in t over the steps)."""
        count = len(self.reach_steps)
        h = T / count
        k = min(int(t / h), count - 1)
        step = self.reach_steps[k]
        return step.radius_start + (step.rate + self.v_max) * (t - k * h)

    def condition(self, name: str) -> ConditionRecord:
        """The condition called ``name``."""
        for c in self.conditions:
            if c.name == name:
                return c
        raise KeyError(name)


@dataclass(frozen=True)
class FailureRecord:
    """A condition a rejected certificate records as failing."""

    agent: str
    condition: str
    slack: float | None


@dataclass(frozen=True)
class CertificateRecord:
    """The certificate's content in typed form (see :func:`read_certificate`)."""

    source: str
    raw: Mapping[str, Any]
    name: str
    state: tuple[str, ...]
    verdict: str
    created: str
    command: str
    spec_sha256: str
    tool: dict[str, str]
    T: Fraction
    tau: Fraction
    dt: Fraction
    ell: int
    objective: str
    #: The safety margin m in [0, 1): every condition holds with relative slack at least m
    #: (0, the theorem's strict inequalities, when the certificate records none).
    margin: Fraction
    steps: int
    epsilon: Fraction
    tol: float
    max_boxes: int
    product_log10_states: float
    agents: tuple[AgentRecord, ...]
    mu: dict[tuple[str, str], Fraction]
    failed: tuple[FailureRecord, ...]
    by_ell: dict[int, float | None]
    solves: int
    default_ell: int | None
    default_d_max: float | None
    default_log10_states: float | None
    default_log10_ratio: float | None
    parameter_ranges: dict[str, tuple[Fraction, Fraction]] = field(default_factory=dict)
    nominal_parameters: dict[str, Fraction] = field(default_factory=dict)
    nominal_log10_states: float | None = None
    nominal_log10_ratio: float | None = None
    #: Why the reach sets have ``steps`` steps (empty when the certificate does not say).
    steps_choice: str = ""

    def short_bounds(self) -> list[tuple[str, str, BoundRecord]]:
        """(agent, bound, record) of every bound whose search did not stop at tol."""
        return [
            (a.name, label, b)
            for a in self.agents
            for label, b in (("M", a.M), ("L_1", a.L1), ("L_2", a.L2))
            if b.stopped in ("budget", "widened", "deadline")
        ]

    @property
    def robust(self) -> bool:
        """Whether the claim is for a family: some parameter is a range."""
        return bool(self.parameter_ranges)

    @property
    def n(self) -> int:
        """State dimension."""
        return len(self.state)

    @property
    def uncertain_start(self) -> bool:
        """Whether some agent starts anywhere in a ball of positive radius around its x0."""
        return any(a.x0_radius != 0 for a in self.agents)

    @property
    def certified(self) -> bool:
        """Whether the verdict is "certified"."""
        return self.verdict == "certified"

    @property
    def edges(self) -> list[tuple[str, str]]:
        """Edges (j, i): agent i reads agent j."""
        return [(j, a.name) for a in self.agents for j in a.neighbors]

    @property
    def spec(self) -> Mapping[str, Any]:
        """The embedded normalised spec (as the certificate spells it)."""
        return self.raw["spec"]  # type: ignore[no-any-return]

    def network(self) -> Network:
        """The network the certificate is about, parsed from the embedded spec."""
        return network_from_mapping(self.spec, f"{self.source} spec")

    def agent(self, name: str) -> AgentRecord:
        """The agent called ``name``."""
        for a in self.agents:
            if a.name == name:
                return a
        raise KeyError(name)

    def achieved_margin(self, agent: AgentRecord, name: str) -> Fraction | None:
        """A lower bound of the relative slack (limit - value) / limit of condition ``name``.

        The value is dt for ``dt_interval`` and d_max for ``d_max_B1`` and ``d_max_B2``; the
        limit is the stated bound, itself no larger than the true one, so 1 - value / bound
        (exact) is at most the true relative slack. None when the condition has no upper
        limit (an agent whose f does not depend on the states) or its bound is not positive.
        """
        bound = agent.condition(name).bound
        if bound is None or not math.isfinite(bound) or bound <= 0:
            return None
        value = self.dt if name == DT_INTERVAL else Fraction(agent.d_max)
        return 1 - value / Fraction(bound)

    def d_max_margin(self, agent: AgentRecord) -> Fraction | None:
        """A lower bound of (min{B1, B2} - d_max) / min{B1, B2}: the smaller of the two."""
        margins = [self.achieved_margin(agent, n) for n in (D_MAX_B1, D_MAX_B2)]
        return None if None in margins else min(m for m in margins if m is not None)

    def smallest_margins(self) -> tuple[Fraction | None, Fraction | None]:
        """The smallest relative slack over the agents of dt's condition and of d_max's
        (lower bounds; None where no agent has one)."""
        dt = [m for a in self.agents if (m := self.achieved_margin(a, DT_INTERVAL)) is not None]
        dm = [m for a in self.agents if (m := self.d_max_margin(a)) is not None]
        return (min(dt) if dt else None, min(dm) if dm else None)

    def log10_cells(self, agent: AgentRecord, d_max: float | None = None) -> float:
        """log10 of agent's cell count: vol(R_i) / (d_max / sqrt(n))^n (as in the product).

        ``d_max`` replaces the agent's own (for the paper's default design).
        """
        n = self.n
        ball = math.pi ** (n / 2) / math.gamma(n / 2 + 1)
        r = float(agent.reach_radius)
        d = agent.d_max if d_max is None else d_max
        cells = ball * r**n / (d / math.sqrt(n)) ** n
        return math.log10(max(1.0, cells))


class _Reader:
    """Field access with errors that name the certificate and the JSON path."""

    def __init__(self, source: str) -> None:
        self.source = source

    def fail(self, field: str, message: str) -> CertificateFieldError:
        return CertificateFieldError(self.source, field, message)

    def get(self, obj: Mapping[str, Any], key: str, where: str) -> Any:
        if not isinstance(obj, Mapping):
            raise self.fail(where or "(top level)", "expected a JSON object.")
        if key not in obj:
            raise self.fail(f"{where}.{key}".lstrip("."), "is missing.")
        return obj[key]

    def exact(self, value: Any, field: str) -> Fraction:
        if isinstance(value, bool) or value is None:
            raise self.fail(field, f"expected a number, got {value!r}.")
        if isinstance(value, int):
            return Fraction(value)
        if isinstance(value, float) and math.isfinite(value):
            return Fraction(value)
        if isinstance(value, str):
            try:
                return Fraction(value)
            except (ValueError, ZeroDivisionError):
                pass
        raise self.fail(field, f"expected an exact number, got {value!r}.")

    def real(self, value: Any, field: str, optional: bool = False) -> float:
        if value is None and optional:
            return math.nan
        if isinstance(value, bool) or not isinstance(value, int | float | str):
            raise self.fail(field, f"expected a number, got {value!r}.")
        try:
            out = float(Fraction(value)) if isinstance(value, str) else float(value)
        except (ValueError, ZeroDivisionError):
            raise self.fail(field, f"expected a number, got {value!r}.") from None
        return out

    def text(self, value: Any, field: str) -> str:
        if not isinstance(value, str):
            raise self.fail(field, f"expected a string, got {value!r}.")
        return value

    def integer(self, value: Any, field: str) -> int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.fail(field, f"expected an integer, got {value!r}.")
        return value

    def point(self, value: Any, field: str) -> tuple[Fraction, ...]:
        return tuple(self.exact(v, f"{field}[{k}]") for k, v in enumerate(self.items(value, field)))

    def items(self, value: Any, field: str) -> Sequence[Any]:
        if not isinstance(value, list):
            raise self.fail(field, f"expected a list, got {type(value).__name__}.")
        return value


def _bound(rd: _Reader, obj: Any, where: str) -> BoundRecord:
    upper = rd.real(rd.get(obj, "upper", where), f"{where}.upper")
    lower = rd.real(rd.get(obj, "lower", where), f"{where}.lower")
    gap_raw = obj.get("gap") if isinstance(obj, Mapping) else None
    gap = math.inf if gap_raw is None else rd.real(gap_raw, f"{where}.gap")
    boxes = obj.get("boxes", 0) if isinstance(obj, Mapping) else 0
    stopped = obj.get("stopped", "") if isinstance(obj, Mapping) else ""
    form = obj.get("form", "joint") if isinstance(obj, Mapping) else "joint"
    return BoundRecord(
        lower,
        upper,
        gap,
        boxes if isinstance(boxes, int) else 0,
        stopped if isinstance(stopped, str) else "",
        form if isinstance(form, str) else "joint",
    )


def _agent(rd: _Reader, index: int, obj: Any) -> AgentRecord:
    where = f"agents[{index}]"
    g = rd.get
    conditions = []
    cond_obj = g(obj, "conditions", where)
    for name in CONDITIONS:
        c = g(cond_obj, name, f"{where}.conditions")
        cw = f"{where}.conditions.{name}"
        bound = g(c, "bound", cw)
        slack = g(c, "slack", cw)
        conditions.append(
            ConditionRecord(
                name,
                None if bound is None else rd.real(bound, f"{cw}.bound"),
                None if slack is None else rd.real(slack, f"{cw}.slack"),
                bool(g(c, "holds", cw)),
            )
        )
    reach_sets = g(obj, "reach", where)
    reach = g(reach_sets, "R", f"{where}.reach")
    inflated = g(reach_sets, "inflated", f"{where}.reach")
    steps = []
    for k, step in enumerate(rd.items(g(obj, "reach_steps", where), f"{where}.reach_steps")):
        sw = f"{where}.reach_steps[{k}]"
        steps.append(
            ReachStepRecord(
                rd.exact(g(step, "radius_start", sw), f"{sw}.radius_start"),
                rd.exact(g(step, "rate", sw), f"{sw}.rate"),
            )
        )
    if not steps:
        raise rd.fail(f"{where}.reach_steps", "lists no step.")
    return AgentRecord(
        index=index,
        name=rd.text(g(obj, "name", where), f"{where}.name"),
        x0=tuple(
            rd.exact(v, f"{where}.x0[{k}]")
            for k, v in enumerate(rd.items(g(obj, "x0", where), f"{where}.x0"))
        ),
        x0_radius=rd.exact(obj.get("x0_radius", 0), f"{where}.x0_radius"),
        v_max=rd.exact(g(obj, "v_max", where), f"{where}.v_max"),
        lam=rd.exact(g(obj, "lambda", where), f"{where}.lambda"),
        neighbors=tuple(
            rd.text(v, f"{where}.neighbors[{k}]")
            for k, v in enumerate(rd.items(g(obj, "neighbors", where), f"{where}.neighbors"))
        ),
        d_max=rd.real(g(obj, "d_max", where), f"{where}.d_max"),
        d_max_exact=rd.exact(g(obj, "d_max", where), f"{where}.d_max"),
        r=rd.exact(g(obj, "r", where), f"{where}.r"),
        reach_center=rd.point(g(reach, "center", f"{where}.reach.R"), f"{where}.reach.R.center"),
        reach_radius=rd.exact(g(reach, "radius", f"{where}.reach.R"), f"{where}.reach.R.radius"),
        inflated_center=rd.point(
            g(inflated, "center", f"{where}.reach.inflated"), f"{where}.reach.inflated.center"
        ),
        inflated_radius=rd.exact(
            g(inflated, "radius", f"{where}.reach.inflated"), f"{where}.reach.inflated.radius"
        ),
        reach_steps=tuple(steps),
        M=_bound(rd, g(obj, "M", where), f"{where}.M"),
        L1=_bound(rd, g(obj, "L1", where), f"{where}.L1"),
        L2=_bound(rd, g(obj, "L2", where), f"{where}.L2"),
        M_bold=rd.real(g(obj, "M_bold", where), f"{where}.M_bold"),
        mu_bold=rd.real(g(obj, "mu_bold", where), f"{where}.mu_bold"),
        conditions=tuple(conditions),
    )


def read_certificate(cert: Mapping[str, Any], source: str = "certificate") -> CertificateRecord:
    """Validate ``cert`` for rendering and return its typed view.

    Raises
    ------
    CertificateFieldError
        Naming ``source`` and the JSON path of the first missing or malformed field.
    """
    rd = _Reader(source)
    if not isinstance(cert, Mapping):
        raise rd.fail("(top level)", "a certificate is a JSON object.")
    fmt = cert.get("format")
    if fmt != FORMAT:
        raise rd.fail("format", f"expected {FORMAT!r}, got {fmt!r}.")
    g = rd.get
    spec = g(cert, "spec", "")
    agents = tuple(
        _agent(rd, k, a) for k, a in enumerate(rd.items(g(cert, "agents", ""), "agents"))
    )
    if not agents:
        raise rd.fail("agents", "the certificate lists no agents.")
    names = {a.name for a in agents}
    mu = _mu(rd, cert, names)
    failed = _failed(rd, cert)
    search = cert.get("design_search") or {}
    by_ell = _by_ell(rd, search)
    reach = g(cert, "reach_construction", "")
    settings = g(cert, "bounds_settings", "")
    tool = g(cert, "tool", "")
    return CertificateRecord(
        source=source,
        raw=cert,
        name=rd.text(g(spec, "name", "spec"), "spec.name"),
        state=tuple(
            rd.text(s, f"spec.state[{k}]")
            for k, s in enumerate(rd.items(g(spec, "state", "spec"), "spec.state"))
        ),
        verdict=rd.text(g(cert, "verdict", ""), "verdict"),
        created=str(cert.get("created", "")),
        command=str(cert.get("command", "")),
        spec_sha256=rd.text(g(cert, "spec_sha256", ""), "spec_sha256"),
        tool={str(k): str(v) for k, v in tool.items()} if isinstance(tool, Mapping) else {},
        T=rd.exact(g(cert, "T", ""), "T"),
        tau=rd.exact(g(cert, "tau", ""), "tau"),
        dt=rd.exact(g(cert, "dt", ""), "dt"),
        ell=rd.integer(g(cert, "ell", ""), "ell"),
        objective=rd.text(g(cert, "objective", ""), "objective"),
        margin=rd.exact(cert["margin"], "margin") if "margin" in cert else Fraction(0),
        steps=rd.integer(g(reach, "steps", "reach_construction"), "reach_construction.steps"),
        epsilon=rd.exact(g(reach, "epsilon", "reach_construction"), "reach_construction.epsilon"),
        tol=rd.real(g(settings, "tol", "bounds_settings"), "bounds_settings.tol"),
        max_boxes=rd.integer(
            g(settings, "max_boxes", "bounds_settings"), "bounds_settings.max_boxes"
        ),
        steps_choice=str(settings.get("steps_choice", "")) if isinstance(settings, Mapping) else "",
        product_log10_states=rd.real(g(cert, "product_log10_states", ""), "product_log10_states"),
        agents=agents,
        mu=mu,
        failed=failed,
        by_ell=dict(sorted(by_ell.items())),
        solves=int(search.get("solves", 0)) if isinstance(search, Mapping) else 0,
        **_default_fields(rd, cert.get("default_design")),
        **_robust_fields(rd, cert),
    )


def _mu(rd: _Reader, cert: Mapping[str, Any], names: set[str]) -> dict[tuple[str, str], Fraction]:
    """The ratios mu(j, i) by edge (j, i), exactly."""
    g = rd.get
    mu: dict[tuple[str, str], Fraction] = {}
    for k, m in enumerate(rd.items(g(cert, "mu", ""), "mu")):
        where = f"mu[{k}]"
        j = rd.text(g(m, "from", where), f"{where}.from")
        i = rd.text(g(m, "to", where), f"{where}.to")
        if j not in names or i not in names:
            raise rd.fail(where, f"names an agent that is not in the certificate: {j!r} -> {i!r}.")
        mu[(j, i)] = rd.exact(g(m, "value", where), f"{where}.value")
    return mu


def _failed(rd: _Reader, cert: Mapping[str, Any]) -> tuple[FailureRecord, ...]:
    """The failed conditions the certificate lists."""
    g = rd.get
    return tuple(
        FailureRecord(
            str(f.get("agent", "")) if isinstance(f, Mapping) else "",
            rd.text(g(f, "condition", f"failed[{k}]"), f"failed[{k}].condition"),
            None
            if not isinstance(f, Mapping) or f.get("slack") is None
            else rd.real(f["slack"], f"failed[{k}].slack"),
        )
        for k, f in enumerate(rd.items(g(cert, "failed", ""), "failed"))
    )


def _by_ell(rd: _Reader, search: object) -> dict[int, float | None]:
    """The design search's objective by ell (None where infeasible)."""
    by_ell: dict[int, float | None] = {}
    for key, value in (search.get("by_ell") or {}).items() if isinstance(search, Mapping) else ():
        try:
            ell = int(key)
        except ValueError:
            raise rd.fail(f"design_search.by_ell.{key}", "keys are integers ell.") from None
        by_ell[ell] = None if value is None else rd.real(value, f"design_search.by_ell.{key}")
    return by_ell


def _default_fields(rd: _Reader, default: object) -> dict[str, Any]:
    """The paper's default design (informative): its ell, d_max, states and ratio."""
    if not isinstance(default, Mapping):
        return {"default_ell": None, "default_d_max": None, "default_log10_states": None,
                "default_log10_ratio": None}  # fmt: skip

    def real(key: str) -> float | None:
        return rd.real(default[key], f"default_design.{key}") if key in default else None

    return {
        "default_ell": default.get("ell"),
        "default_d_max": real("d_max"),
        "default_log10_states": real("product_log10_states"),
        "default_log10_ratio": real("log10_ratio"),
    }


def _robust_fields(rd: _Reader, cert: Mapping[str, Any]) -> dict[str, Any]:
    """The parameter box and the nominal comparison of a robust certificate (else empty)."""
    ranges: dict[str, tuple[Fraction, Fraction]] = {}
    stated = cert.get("parameter_ranges") or {}
    if not isinstance(stated, Mapping):
        raise rd.fail("parameter_ranges", "expected a mapping from names to {lo, hi}.")
    for k, entry in stated.items():
        where = f"parameter_ranges.{k}"
        ranges[str(k)] = (
            rd.exact(rd.get(entry, "lo", where), f"{where}.lo"),
            rd.exact(rd.get(entry, "hi", where), f"{where}.hi"),
        )
    nominal = cert.get("nominal_design")
    if not isinstance(nominal, Mapping):
        return {"parameter_ranges": ranges}
    values = nominal.get("parameters") or {}
    return {
        "parameter_ranges": ranges,
        "nominal_parameters": {
            str(k): rd.exact(v, f"nominal_design.parameters.{k}") for k, v in values.items()
        },
        "nominal_log10_states": rd.real(
            rd.get(nominal, "product_log10_states", "nominal_design"),
            "nominal_design.product_log10_states",
        ),
        "nominal_log10_ratio": rd.real(
            rd.get(nominal, "log10_ratio", "nominal_design"), "nominal_design.log10_ratio"
        ),
    }
