"""Measured states: a file giving every agent's state and the error radius of the measurement.

Read with the spec files' exact reading of numbers (YAML, JSON or TOML; nothing in the file
is executed)::

    network: consensus          # optional: must match the spec's name
    radius: 0.01                # optional: every measurement's error radius (default 0)
    states:                     # every agent of the network
      a1: [0.1, 0.2]                        # the measured state; error radius from `radius`
      a2: {x: [0.3, 0.1], radius: 0.02}     # its own error radius

The agent's true state lies in the closed ball of that radius around the measured state;
:func:`measured_network` makes that ball the agent's set of initial states (``x0`` the
measured state, ``x0_radius`` the error radius), so a certificate of the returned network
covers every state the measurement allows.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from fractions import Fraction
from pathlib import Path

from dynamics.errors import ModelError, SpecError
from dynamics.network import Network
from dynamics.numbers import to_exact
from dynamics.spec import read_mapping

__all__ = ["load_states", "measured_network"]

_KEYS = ("network", "radius", "states")


def load_states(path: str | Path, network: Network) -> Network:
    """``network`` started from the measured states of the file at ``path``.

    Raises
    ------
    SpecError
        For an unreadable file or a measurement that does not fit the network, naming the
        file and the field (``states.a2.radius``).
    """
    source = str(path)
    data = read_mapping(path)
    return measured_network(data, network, source)


def measured_network(data: object, network: Network, source: str = "<states>") -> Network:
    """``network`` started from measured states given as parsed data (numbers exact).

    Raises
    ------
    SpecError
        Naming ``source`` and the offending field.
    """
    try:
        return _build(data, network)
    except ModelError as exc:
        raise SpecError(source, exc.field, exc.message) from None


def _radius(value: object, where: str) -> Fraction:
    r = to_exact(value, where)
    if r < 0:
        raise ModelError(where, f"an error radius is >= 0, got {value}.")
    return r


def _build(data: object, network: Network) -> Network:
    if not isinstance(data, Mapping):
        raise ModelError("", "a states file holds a mapping with keys " + ", ".join(_KEYS) + ".")
    for key in data:
        if key not in _KEYS:
            raise ModelError(str(key), f"unknown key {key!r}; expected one of {', '.join(_KEYS)}.")
    name = data.get("network", network.name)
    if name != network.name:
        raise ModelError(
            "network", f"the states are of the network {name!r}, the spec is {network.name!r}."
        )
    default = _radius(data.get("radius", 0), "radius")
    states = data.get("states")
    if not isinstance(states, Mapping) or not states:
        raise ModelError("states", "expected a mapping from every agent's name to its state.")
    for agent in states:
        if agent not in network.names:
            raise ModelError(f"states.{agent}", f"{agent!r} is not an agent of {network.name}.")
    agents = []
    for agent in network.agents:
        where = f"states.{agent.name}"
        if agent.name not in states:
            raise ModelError(where, f"agent {agent.name} has no measured state.")
        value = states[agent.name]
        radius = default
        if isinstance(value, Mapping):
            extra = sorted(set(map(str, value)) - {"x", "radius"})
            if extra or "x" not in value:
                raise ModelError(where, "expected a list of numbers or a mapping {x, radius}.")
            if "radius" in value:
                radius = _radius(value["radius"], f"{where}.radius")
            where, value = f"{where}.x", value["x"]
        if not isinstance(value, list) or len(value) != network.n:
            raise ModelError(where, f"expected {network.n} numbers (the spec's state).")
        x0 = tuple(to_exact(v, f"{where}[{k}]") for k, v in enumerate(value))
        agents.append(dataclasses.replace(agent, x0=x0, x0_radius=radius))
    return dataclasses.replace(network, agents=tuple(agents))
