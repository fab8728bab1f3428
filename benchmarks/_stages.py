"""Thread CPU seconds per pipeline stage, measured from outside the library.

The library's functions are wrapped by name (``module:qualname``), so the same measurement
runs on any commit: a stage lists every name its work has had, and a name a commit does not
have is skipped. Time is exclusive: a wrapped call charges its own thread CPU time (time
spent in wrapped calls below it is theirs) to the path of stage labels above it, so
``bounds > reach > choice > search`` is the searches of the reach-step choice. Each thread
keeps its own path (a pipelined horizon certified beside the plan is counted apart).
"""

from __future__ import annotations

import functools
import importlib
import sys
import threading
import time
from collections import defaultdict
from collections.abc import Callable
from typing import Any

__all__ = ["MAJOR", "Stages", "install"]

#: stage label -> the functions that make it up (under every name they have had).
WRAPPED: dict[str, tuple[str, ...]] = {
    "bounds": ("certify.bounds.compute:compute_bounds",),
    "reach": (
        "certify.bounds.reach:construct_reach_sets",
        "certify.bounds.affine:affine_reach_sets",
    ),
    "choice": (
        "certify.bounds.reach:choose_steps",
        "certify.bounds.reach:_chain_guesses",
        "certify.bounds.steps:choose_count",
    ),
    "search": ("certify.bounds.search:maximise",),
    "confirm": (
        "certify.bounds.confirmation:CheckerConfirmation.covers",
        "certify.bounds.confirmation:CheckerConfirmation.lower",
    ),
    "design": ("certify.design.program:design_network",),
    "certificate": (
        "certify.certificate.writer:build_certificate",
        "certify.design.conditions:verify_design",
    ),
    "check": ("certify.check:check_certificate",),
    "abstraction": ("certify.abstraction.transition_system:Abstraction.from_certificate",),
    "plan": ("certify.planning.run:_plan_horizon",),
    "execute": ("certify.planning.run:_execute_horizon",),
}

#: The stages a path is reported under (the last of them on the path), in pipeline order.
MAJOR = (
    "choice",
    "reach",
    "bounds",
    "design",
    "certificate",
    "check",
    "abstraction",
    "plan",
    "execute",
)

#: Parts of a major stage (the last of them on the path after it).
MINOR = ("search", "confirm")


class Stages:
    """Exclusive thread CPU seconds per path of stage labels, per thread."""

    def __init__(self) -> None:
        self.seconds: dict[tuple[str, ...], float] = defaultdict(float)
        self._local = threading.local()
        self._lock = threading.Lock()

    def _state(self) -> Any:
        state = self._local
        if not hasattr(state, "path"):
            state.path = []
            state.mark = time.thread_time()
        return state

    def enter(self, label: str) -> None:
        state = self._state()
        now = time.thread_time()
        if state.path:
            self._charge(tuple(state.path), now - state.mark)
        state.path.append(label)
        state.mark = now

    def leave(self) -> None:
        state = self._state()
        now = time.thread_time()
        self._charge(tuple(state.path), now - state.mark)
        state.path.pop()
        state.mark = now

    def _charge(self, path: tuple[str, ...], seconds: float) -> None:
        with self._lock:
            self.seconds[path] += seconds

    def snapshot(self) -> dict[tuple[str, ...], float]:
        """The seconds so far (a copy)."""
        with self._lock:
            return dict(self.seconds)

    @staticmethod
    def split(
        seconds: dict[tuple[str, ...], float],
    ) -> dict[tuple[str, str], float]:
        """Seconds per (major stage, minor part or ''), from path seconds."""
        out: dict[tuple[str, str], float] = defaultdict(float)
        for path, s in seconds.items():
            majors = [k for k, label in enumerate(path) if label in MAJOR]
            if not majors:
                continue
            top = majors[-1]
            minors = [label for label in path[top + 1 :] if label in MINOR]
            out[(path[top], minors[-1] if minors else "")] += s
        return dict(out)

    @staticmethod
    def difference(
        after: dict[tuple[str, ...], float], before: dict[tuple[str, ...], float]
    ) -> dict[tuple[str, ...], float]:
        """after - before, path by path."""
        return {k: v - before.get(k, 0.0) for k, v in after.items()}


def _resolve(name: str) -> tuple[Any, str, Any] | None:
    """(owner, attribute, function) of ``module:qualname``, None where it does not exist."""
    module_name, qualname = name.split(":")
    try:
        owner: Any = importlib.import_module(module_name)
    except ImportError:
        return None
    parts = qualname.split(".")
    for part in parts[:-1]:
        owner = getattr(owner, part, None)
        if owner is None:
            return None
    function = owner.__dict__.get(parts[-1]) if isinstance(owner, type) else None
    if function is None:
        function = getattr(owner, parts[-1], None)
    if function is None:
        return None
    return owner, parts[-1], function


def _wrap(stages: Stages, label: str, function: Callable[..., Any]) -> Callable[..., Any]:
    inner = function.__func__ if isinstance(function, (classmethod, staticmethod)) else function

    @functools.wraps(inner)
    def timed(*args: Any, **kwargs: Any) -> Any:
        stages.enter(label)
        try:
            return inner(*args, **kwargs)
        finally:
            stages.leave()

    if isinstance(function, classmethod):
        return classmethod(timed)  # type: ignore[return-value]
    if isinstance(function, staticmethod):
        return staticmethod(timed)  # type: ignore[return-value]
    return timed


def install(stages: Stages) -> list[str]:
    """Wrap every function of :data:`WRAPPED` that exists; the names wrapped.

    A module-level function is replaced wherever it was imported by name (every loaded
    module's attribute holding it), so calls through ``from x import f`` are timed too.
    """
    for module in ("certify.pipeline", "certify.online", "certify.planning", "certify.check"):
        importlib.import_module(module)
    done = []
    for label, names in WRAPPED.items():
        for name in names:
            found = _resolve(name)
            if found is None:
                continue
            owner, attribute, function = found
            timed = _wrap(stages, label, function)
            if isinstance(owner, type):
                setattr(owner, attribute, timed)
            else:
                for module in list(sys.modules.values()):
                    namespace = getattr(module, "__dict__", None)
                    if not namespace:
                        continue
                    for key, value in list(namespace.items()):
                        if value is function:
                            setattr(module, key, timed)
            done.append(name)
    return done
