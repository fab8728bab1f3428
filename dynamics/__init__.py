"""The network model: agents, networks, symbolic dynamics and spec files.

A :class:`Network` is the paper's setting (single:integrator), (input:bound): N agents with
common state dimension n, each with an initial state X_i0, an input bound v_max(i), an
ordered neighbour list and a drift f_i given symbolically, over a horizon [0, T] with a
technical duration 0 < tau < T.
"""

from dynamics.agent import Agent
from dynamics.coupling import Dynamics, ExplicitDynamics, PairwiseCoupling
from dynamics.derivatives import real_diff, real_jacobian
from dynamics.domain import DomainCondition
from dynamics.errors import ExpressionError, ModelError, SpecError
from dynamics.expressions import FUNCTIONS, expression_text, parse_condition, parse_expression
from dynamics.generators import pairwise_ring
from dynamics.network import Network
from dynamics.numbers import as_written, format_exact, to_exact
from dynamics.spec import (
    EXAMPLE_PREFIX,
    did_you_mean,
    dump_spec,
    example_names,
    example_text,
    load_network,
    network_from_mapping,
    network_to_mapping,
    parse_spec_text,
    read_mapping,
)
from dynamics.states import load_states, measured_network
from dynamics.symbols import neighbor_symbols, own_symbols

__all__ = [
    "EXAMPLE_PREFIX",
    "FUNCTIONS",
    "Agent",
    "DomainCondition",
    "Dynamics",
    "ExplicitDynamics",
    "ExpressionError",
    "ModelError",
    "Network",
    "PairwiseCoupling",
    "SpecError",
    "as_written",
    "did_you_mean",
    "dump_spec",
    "example_names",
    "example_text",
    "expression_text",
    "format_exact",
    "load_network",
    "load_states",
    "measured_network",
    "neighbor_symbols",
    "network_from_mapping",
    "network_to_mapping",
    "own_symbols",
    "pairwise_ring",
    "parse_condition",
    "parse_expression",
    "parse_spec_text",
    "read_mapping",
    "real_diff",
    "real_jacobian",
    "to_exact",
]
