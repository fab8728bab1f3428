"""Consistent forgeries: one claim made false, every field that depends on it recomputed.

An attacker who edits a certificate by hand recomputes what the checker recomputes, so that
the arithmetic still agrees. Each forgery below makes one claim false and then recomputes,
with this module's own arithmetic (exact fractions and mpmath at 50 digits, none of the
producer's or the checker's functions), every dependent field: the reach radii from the
rates, the inflated radii, r = lambda v_max dt, M_bold, mu_bold, each condition's bound,
slack and holds, the state count and the spec hash. ``certify check`` must fail, naming the
forged claim.
"""

from __future__ import annotations

import copy
import hashlib
import json
import math
from collections.abc import Callable
from fractions import Fraction
from pathlib import Path
from typing import Any

import mpmath
import pytest

from certify.bounds.compute import BoundSettings
from certify.check import CertificateError, check_certificate
from certify.cli.commands import main
from certify.pipeline import certify_network
from dynamics import load_network, parse_spec_text

mpmath.mp.dps = 50

SPEC = """
name: forge
state: [x]
horizon: {T: 0.5, tau: 0.25}
agents:
  - {name: a, x0: [2], v_max: 1, neighbors: [], f: ["-0.1*x"]}
  - {name: z, x0: [-3], v_max: 1, neighbors: [], f: ["0"]}
  - {name: b, x0: [0], v_max: 1, neighbors: [c], f: ["0.3*(x_c - x)"]}
  - {name: c, x0: [1], v_max: 1/2, neighbors: [b], f: ["0.2*sin(x_b - x)"]}
"""


@pytest.fixture(scope="module")
def honest() -> dict[str, Any]:
    run = certify_network(parse_spec_text(SPEC), BoundSettings(tol=0.01))
    assert run.check.ok
    cert: dict[str, Any] = json.loads(json.dumps(run.certificate))
    assert check_certificate(copy.deepcopy(cert)).ok
    return cert


# -- the forger's own arithmetic ---------------------------------------------------------


def Q(value: object) -> Fraction:
    """The exact value a stored number states."""
    if isinstance(value, int | float):
        return Fraction(value)
    return Fraction(str(value))


def mp(q: Fraction) -> mpmath.mpf:
    """``q`` at the working precision."""
    return mpmath.mpf(q.numerator) / q.denominator


def text(q: Fraction) -> str:
    return str(q.numerator) if q.denominator == 1 else f"{q.numerator}/{q.denominator}"


def down(x: mpmath.mpf) -> float:
    """A binary64 number at most ``x``."""
    f = float(x)
    return f if mpmath.mpf(f) <= x else math.nextafter(f, -math.inf)


def agent(cert: dict[str, Any], name: str) -> dict[str, Any]:
    return next(a for a in cert["agents"] if a["name"] == name)


def rehash(cert: dict[str, Any]) -> None:
    canonical = json.dumps(cert["spec"], sort_keys=True, separators=(",", ":"), ensure_ascii=True)
    cert["spec_sha256"] = hashlib.sha256(canonical.encode("ascii")).hexdigest()


def recompute(cert: dict[str, Any]) -> dict[str, Any]:
    """Every derived field from the certificate's primary numbers, the forger's way."""
    T, tau, dt = Q(cert["T"]), Q(cert["tau"]), Q(cert["dt"])
    construction = cert["reach_construction"]
    steps, eps = construction["steps"], Q(construction["epsilon"])
    h = T / steps
    n = len(cert["spec"]["state"])
    by_name = {a["name"]: a for a in cert["agents"]}
    radius_R: dict[str, Fraction] = {}
    for a in cert["agents"]:
        v = Q(a["v_max"])
        r = [eps + Q(a.get("x0_radius", 0))]
        for row in a["reach_steps"]:
            row["radius_start"] = text(r[-1])
            r.append(r[-1] + (Q(row["rate"]) + v) * h)
        rates = [Q(row["rate"]) for row in a["reach_steps"]]
        j = min(int((T - tau) / h), steps - 1)
        before = r[j] + (rates[j] + v) * (T - tau - j * h)
        inflated = before + (Q(a["M"]["upper"]) + v) * tau
        a["reach"]["R"]["radius"] = text(r[-1])
        a["reach"]["inflated"]["radius"] = text(inflated)
        a["r"] = text(Q(a["lambda"]) * v * dt)
        radius_R[a["name"]] = r[-1]
    mu = {(e["from"], e["to"]): Q(e["value"]) for e in cert["mu"]}
    total = mpmath.mpf(0)
    unit = mpmath.pi ** (mpmath.mpf(n) / 2) / mpmath.gamma(mpmath.mpf(n) / 2 + 1)
    for a in cert["agents"]:
        name, v, lam = a["name"], Q(a["v_max"]), Q(a["lambda"])
        l1, l2, d = mp(Q(a["L1"]["upper"])), mp(Q(a["L2"]["upper"])), mp(Q(a["d_max"]))
        mb = mpmath.sqrt(
            sum(
                (mp(Q(by_name[j]["M"]["upper"]) + Q(by_name[j]["v_max"]))) ** 2
                for j in a["neighbors"]
            )
        )
        mub = mpmath.sqrt(sum(mp(mu.get((j, name), Fraction(0))) ** 2 for j in a["neighbors"]))
        a["M_bold"], a["mu_bold"] = float(mb), float(mub)
        vv, lm, t = mp(v), mp(lam), mp(dt)
        denominator = l1 * mb + l2 * lm * vv
        dt_max = (1 - lm) * vv / denominator if denominator != 0 else None
        b1 = 2 * (1 - lm) * vv * t / (1 + (l1 * mub + l2) * t)
        b2 = (2 * (1 - lm) * vv * t - 2 * denominator * t * t) / (1 + l1 * t * mub)
        for cname, limit, value in (
            ("dt_interval", dt_max, t),
            ("d_max_B1", b1, d),
            ("d_max_B2", b2, d),
        ):
            entry = a["conditions"][cname]
            if limit is None:
                entry.update(bound=None, slack=None, holds=True)
            else:
                entry.update(
                    bound=down(limit), slack=down(limit - value), holds=bool(limit > value)
                )
        cells = unit * (mp(radius_R[name]) * mpmath.sqrt(n) / d) ** n
        total += max(mpmath.log10(cells), 0) if cells > 0 else 0
    cert["product_log10_states"] = float(total)
    return cert


def checked(cert: dict[str, Any], spec: str | None = None) -> list[str]:
    """The checker's failures for ``cert`` (a structural refusal is one failure)."""
    own = parse_spec_text(spec) if spec is not None else None
    try:
        report = check_certificate(json.loads(json.dumps(cert)), None, own)
    except CertificateError as exc:
        return [f"malformed: {exc}"]
    return [str(f) for f in report.failures]


# -- the forgeries -----------------------------------------------------------------------


def negative_rates(c: dict[str, Any]) -> None:
    for row in agent(c, "a")["reach_steps"]:
        row["rate"] = text(-Q(row["rate"]))  # the covers prove |f|^2 <= rate^2: unchanged


def trivial_rates(c: dict[str, Any]) -> None:
    for row in agent(c, "z")["reach_steps"]:
        row["rate"] = text(-Q(agent(c, "z")["v_max"]))  # the reach set shrinks to a point


def negative_norm(label: str, who: str) -> Callable[[dict[str, Any]], None]:
    def forge(c: dict[str, Any]) -> None:
        b = agent(c, who)[label]
        b["upper"], b["lower"] = -b["upper"], -b["upper"]
        b["gap"], b["witness"] = 0.0, []

    return forge


def negative_m(c: dict[str, Any]) -> None:
    negative_rates(c)
    negative_norm("M", "a")(c)


def shrunk_rate(c: dict[str, Any]) -> None:
    row = agent(c, "b")["reach_steps"][-1]
    row["rate"] = text(Q(row["rate"]) / 4)


def lowered_m(c: dict[str, Any]) -> None:
    b = agent(c, "b")["M"]
    b["upper"] = b["lower"] = b["upper"] / 4
    b["gap"] = 0.0


def raised_lower(c: dict[str, Any]) -> None:
    b = agent(c, "c")["L1"]
    b["lower"] = b["upper"]
    b["gap"] = 0.0


def witness_outside(c: dict[str, Any]) -> None:
    b = agent(c, "b")["M"]
    b["witness"] = [w + 100.0 for w in b["witness"]]


def small_proof_balls(c: dict[str, Any]) -> None:
    a = agent(c, "a")
    for row in a["reach_steps"]:
        row["proof_radius"] = row["radius_start"]
        if row["cover"] is not None:
            row["cover"]["domain_radii"] = [row["radius_start"]]


def zero_epsilon(c: dict[str, Any]) -> None:
    c["reach_construction"]["epsilon"] = 0


def negative_mu(c: dict[str, Any]) -> None:
    for e in c["mu"]:
        e["value"] = text(-Q(e["value"]))


def small_mu(c: dict[str, Any]) -> None:
    for e in c["mu"]:
        e["value"] = text(Q(e["value"]) / 2)


def non_edge_mu(c: dict[str, Any]) -> None:
    c["mu"].append({"from": "a", "to": "b", "value": 1})


def negative_d_max(c: dict[str, Any]) -> None:
    a = agent(c, "a")
    a["d_max"] = -a["d_max"]


def coarse_d_max(c: dict[str, Any]) -> None:
    for name in ("b", "c"):
        agent(c, name)["d_max"] *= 1.5
    for e in c["mu"]:  # still d_max(j) / d_max(i), exactly
        e["value"] = text(Q(agent(c, e["from"])["d_max"]) / Q(agent(c, e["to"])["d_max"]))


def big_lambda(c: dict[str, Any]) -> None:
    agent(c, "a")["lambda"] = "3/2"


def big_dt(c: dict[str, Any]) -> None:
    c["dt"], c["ell"] = c["T"], 1


def forged_states(c: dict[str, Any]) -> None:
    recompute(c)
    c["product_log10_states"] -= 1.0


def rejected_as_certified(c: dict[str, Any]) -> None:
    c["failed"] = [{"agent": "a", "condition": "d_max_B1", "slack": -1.0}]


#: (name, forgery, whether to recompute the derived fields after it, the claim named).
FORGERIES: list[tuple[str, Callable[[dict[str, Any]], None], bool, str]] = [
    ("negative step rates", negative_rates, True, "reach step 0 rate"),
    ("trivial-f rates below zero", trivial_rates, True, "reach step 0 rate"),
    ("negative L1", negative_norm("L1", "b"), True, "L1"),
    ("negative L2", negative_norm("L2", "c"), True, "L2"),
    ("negative M and rates", negative_m, True, "reach step 0 rate"),
    ("a step rate too small", shrunk_rate, True, "rate"),
    ("M below its proven rate", lowered_m, True, "M"),
    ("a lower bound raised to the upper", raised_lower, True, "L1"),
    ("a witness outside the set", witness_outside, True, "witness"),
    ("rates proven over too small balls", small_proof_balls, True, "reach sets"),
    ("epsilon zero", zero_epsilon, True, "reach sets"),
    ("negative mu", negative_mu, True, "mu"),
    ("mu below d_max(j)/d_max(i)", small_mu, True, "diameters:restrictions"),
    ("mu for a pair that is not an edge", non_edge_mu, True, "mu"),
    ("negative d_max", negative_d_max, True, "d_max"),
    ("d_max coarser than B1, B2 allow", coarse_d_max, True, "d_max_B"),
    ("lambda above 1", big_lambda, True, "lambda"),
    ("dt = T > tau", big_dt, True, "dt < tau"),
    ("state count understated", forged_states, False, "product_log10_states"),
    ("failures listed on a certified verdict", rejected_as_certified, False, "failed"),
]


def test_the_forger_reproduces_an_honest_certificate(honest: dict[str, Any]) -> None:
    """Recomputing an honest certificate's derived fields changes nothing the check sees."""
    again = recompute(copy.deepcopy(honest))
    assert checked(again) == []


@pytest.mark.parametrize(
    ("forge", "recomputed", "claim"),
    [f[1:] for f in FORGERIES],
    ids=[f[0] for f in FORGERIES],
)
def test_consistent_forgery_is_rejected_naming_the_claim(
    honest: dict[str, Any],
    forge: Callable[[dict[str, Any]], None],
    recomputed: bool,
    claim: str,
) -> None:
    cert = copy.deepcopy(honest)
    forge(cert)
    if recomputed:
        recompute(cert)
    failures = checked(cert)
    assert failures, "a forged certificate checked VALID"
    assert any(claim in f for f in failures), failures


def test_negative_rate_forgery_states_a_false_reach_set(honest: dict[str, Any]) -> None:
    """The issue's case: f = -0.1 x, x0 = 2, v_max = 1, T = 0.5."""
    cert = recompute_with(honest, negative_rates)
    forged = float(Q(agent(cert, "a")["reach"]["R"]["radius"]))
    # x' = -0.1 x + 1 from x = 2: x(T) - 2 = 8 (1 - exp(-T/10)).
    moved = 8 * (1 - math.exp(-0.05))
    assert forged < moved  # the forged reach set misses a real trajectory
    assert any("reach step 0 rate" in f for f in checked(cert))


def recompute_with(
    honest: dict[str, Any], forge: Callable[[dict[str, Any]], None]
) -> dict[str, Any]:
    cert = copy.deepcopy(honest)
    forge(cert)
    return recompute(cert)


def test_forged_spec_is_caught_by_the_users_spec(honest: dict[str, Any], tmp_path: Path) -> None:
    """Another network, consistent in itself, passes alone; --spec names the difference."""
    cert = copy.deepcopy(honest)
    entry = next(a for a in cert["spec"]["agents"] if a["name"] == "b")
    entry["f"] = ["(x_c - x)/5"]  # a weaker coupling: every stated upper bound still holds
    for label in ("M", "L1", "L2"):  # and the lower ends, no longer attained, claim nothing
        bound = agent(cert, "b")[label]
        bound.update(lower=0.0, gap=None, witness=[])
        bound.pop("stopped", None)  # a gap of inf is no stop at tol
    rehash(cert)
    assert checked(cert) == []  # a true claim about another network
    failures = checked(cert, SPEC)
    assert any("spec" in f and "agents[2].f[0]" in f for f in failures), failures
    path = tmp_path / "cert.json"
    path.write_text(json.dumps(cert))
    spec = tmp_path / "forge.yaml"
    spec.write_text(SPEC)
    assert main(["check", str(path), "--spec", str(spec)]) == 1
    assert main(["check", str(path)]) == 0


def test_forged_parameter_range_is_caught_by_the_users_spec() -> None:
    text = """
name: family
state: [x]
horizon: {T: 0.5, tau: 0.25}
parameters: {k: [0.1, 0.3]}
agents:
  - {name: a, x0: [1], v_max: 1, neighbors: [b], f: ["k*(x_b - x)"]}
  - {name: b, x0: [0], v_max: 1, neighbors: [a], f: ["k*(x_a - x)"]}
"""
    run = certify_network(parse_spec_text(text), BoundSettings(tol=0.05))
    cert = json.loads(json.dumps(run.certificate))
    assert checked(cert, text) == []
    # Narrowed consistently: the spec, the stated box and every cover's box.
    cert["spec"]["parameters"]["k"] = ["0.1", "0.2"]
    cert["parameter_ranges"]["k"]["hi"] = "0.2"
    for a in cert["agents"]:
        for label in ("M", "L1", "L2"):
            cover = a[label]["cover"]
            if "domain_parameters" in cover:
                cover["domain_parameters"]["k"] = ["0.1", "0.2"]
        for row in a["reach_steps"]:
            if row["cover"] and "domain_parameters" in row["cover"]:
                row["cover"]["domain_parameters"]["k"] = ["0.1", "0.2"]
    rehash(cert)
    failures = checked(cert, text)
    assert any("spec.parameters.k" in f for f in failures), failures


def test_valid_line_names_the_network_and_hash(
    honest: dict[str, Any], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "cert.json"
    path.write_text(json.dumps(honest))
    assert main(["check", str(path)]) == 0
    out = " ".join(capsys.readouterr().out.split())
    assert "network 'forge', 4 agents" in out
    assert honest["spec_sha256"] in out.replace(" ", "")


def test_report_shows_the_spec_hash(honest: dict[str, Any], tmp_path: Path) -> None:
    from reports import write_reports

    write_reports(honest, tmp_path, ["md"])
    text = (tmp_path / "report.md").read_text("utf-8")
    assert honest["spec_sha256"] in text


def test_example_certificate_is_bound_to_its_example(tmp_path: Path) -> None:
    network = load_network("example:consensus")
    run = certify_network(network, BoundSettings(tol=0.05))
    report = check_certificate(json.loads(json.dumps(run.certificate)), None, network)
    assert report.ok
    other = load_network("example:formation")
    report = check_certificate(json.loads(json.dumps(run.certificate)), None, other)
    assert any(f.condition == "spec" for f in report.failures)


# -- malformed certificates: never a traceback --------------------------------------------

from hypothesis import given  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

_JSON_LEAVES = (
    st.none()
    | st.booleans()
    | st.integers(min_value=-(10**30), max_value=10**30)
    | st.floats(allow_nan=False, allow_infinity=False)
    | st.text(max_size=12)
    | st.sampled_from(["1/0", "-1", "0", "1/3", "1e400", "abc", "L", "0.L", "P"])
)
_JSON = st.recursive(
    _JSON_LEAVES,
    lambda inner: (
        st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=6), inner, max_size=3)
    ),
    max_leaves=6,
)


def _paths(node: Any, prefix: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    out = [prefix]
    if isinstance(node, dict):
        for k, v in node.items():
            out.extend(_paths(v, (*prefix, k)))
    elif isinstance(node, list):
        for k, v in enumerate(node):
            out.extend(_paths(v, (*prefix, k)))
    return out


@st.composite
def _edited(draw: st.DrawFn, cert: dict[str, Any]) -> str:
    """The certificate's JSON text with one to three random edits."""
    doc = copy.deepcopy(cert)
    for _ in range(draw(st.integers(1, 3))):
        paths = [p for p in _paths(doc) if p]
        if not paths:
            break
        path = draw(st.sampled_from(paths))
        parent: Any = doc
        for key in path[:-1]:
            parent = parent[key]
        key = path[-1]
        action = draw(st.sampled_from(["delete", "replace", "negate", "wrap"]))
        if action == "delete":
            del parent[key]
        elif action == "replace":
            parent[key] = draw(_JSON)
        elif action == "negate" and isinstance(parent[key], int | float):
            parent[key] = -parent[key]
        else:
            parent[key] = [parent[key]]
    text_ = json.dumps(doc)
    if draw(st.booleans()):  # sometimes raw text edits too: a duplicated key, NaN, a cut
        choice = draw(st.sampled_from(["dup", "nan", "cut", "big"]))
        if choice == "dup":
            text_ = text_.replace('"ell":', '"ell": 1, "ell":', 1)
        elif choice == "nan":
            text_ = text_.replace('"T":', '"T": NaN, "x":', 1)
        elif choice == "cut":
            text_ = text_[: draw(st.integers(0, len(text_)))]
        else:
            text_ = text_.replace('"ell": ', '"ell": 1e400, "y": ', 1)
    return text_


@pytest.fixture(scope="module")
def small_cert() -> dict[str, Any]:
    small = """
name: small
state: [x]
horizon: {T: 0.5, tau: 0.25}
agents:
  - {name: a, x0: [1], v_max: 1, neighbors: [b], f: ["0.3*(x_b - x)"]}
  - {name: b, x0: [0], v_max: 1, neighbors: [], f: ["-x/2"]}
"""
    run = certify_network(parse_spec_text(small), BoundSettings(tol=0.05))
    out: dict[str, Any] = json.loads(json.dumps(run.certificate))
    return out


def test_random_edits_never_give_a_traceback(small_cert: dict[str, Any], tmp_path: Path) -> None:
    path = tmp_path / "edited.json"

    @given(_edited(small_cert))
    def run(text_: str) -> None:
        path.write_text(text_)
        # main() returns an exit code for every handled outcome; anything else escapes here.
        code = main(["check", str(path)])
        assert code in (0, 1, 2)

    run()


@pytest.mark.parametrize(
    ("edit", "field"),
    [
        (lambda c: c["agents"][0].pop("M"), "agents[0].M: missing"),
        (lambda c: c["agents"][0]["reach_steps"][0].pop("rate"), "reach_steps[0].rate: missing"),
        (lambda c: c["mu"].__setitem__(0, 3), "mu[0]"),
        (lambda c: c.__setitem__("conditions", []), "conditions: not a field"),
        (lambda c: c["agents"][0]["conditions"]["d_max_B1"].pop("slack"), "d_max_B1.slack"),
        (lambda c: c.__setitem__("mu", c["mu"] * 2), "a second ratio for the edge"),
        (lambda c: c["agents"][1].__setitem__("colour", "red"), "agents[1].colour"),
    ],
    ids=[
        "no M",
        "no rate",
        "mu entry a number",
        "conditions at top",
        "no slack",
        "mu twice",
        "extra",
    ],
)
def test_malformed_certificates_are_one_error_line(
    small_cert: dict[str, Any],
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    edit: Callable[[dict[str, Any]], None],
    field: str,
) -> None:
    cert = copy.deepcopy(small_cert)
    edit(cert)
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(cert))
    assert main(["check", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: "), err
    assert err.count("\n") == 1, err
    assert field in err, err


def test_duplicate_keys_and_huge_numbers_are_refused(
    small_cert: dict[str, Any], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    text_ = json.dumps(small_cert)
    path = tmp_path / "bad.json"
    for bad, said in (
        (text_.replace('"ell":', '"ell": 3, "ell":', 1), "appears twice"),
        (
            text_.replace('"product_log10_states": ', '"product_log10_states": 1e400, "z": ', 1),
            "too large",
        ),
        (text_.replace('"product_log10_states": ', '"product_log10_states": NaN, "z": ', 1), "NaN"),
    ):
        path.write_text(bad)
        assert main(["check", str(path)]) == 2
        err = capsys.readouterr().err
        assert said in err, err
