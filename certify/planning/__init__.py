"""Reach-avoid planning on the certified abstraction, executed by the feedback law.

``plan(network, task)`` certifies the network horizon after horizon, chooses on each
horizon's transition systems a discrete plan that uses only certified, provably safe
transitions, executes it on the coupled dynamics with the hybrid feedback law and confirms
it in continuous time. Tasks (goals, obstacles, a separation) are read from YAML, JSON or
TOML files with :func:`load_task`.
"""

from certify.planning.run import HorizonRecord, PlanResult, StepRecord, Violation, plan
from certify.planning.task import Region, Task, load_task, task_from_mapping, task_names

__all__ = [
    "HorizonRecord",
    "PlanResult",
    "Region",
    "StepRecord",
    "Task",
    "Violation",
    "load_task",
    "plan",
    "task_from_mapping",
    "task_names",
]
