"""Spinning the three nodes in-process on one executor (plain pytest, no launch_testing)."""

from __future__ import annotations

import time

from rclpy.parameter import Parameter

from wmr_controller.nodes.controller_node import ControllerNode
from wmr_controller.nodes.main import make_executor
from wmr_controller.nodes.path_publisher_node import PathPublisherNode
from wmr_sim.plant_node import PlantNode

NODE_CLASSES = {
    "plant_sim": PlantNode,
    "ct_controller": ControllerNode,
    "path_publisher": PathPublisherNode,
}


def overrides(values: dict) -> list[Parameter]:
    """Parameter overrides. An empty list is left out: rclpy would take it for a byte array
    (and every list parameter here defaults to empty)."""
    return [Parameter(n, value=v) for n, v in values.items() if not (isinstance(v, list) and not v)]


def make_nodes(context, params: dict, names=("path_publisher", "ct_controller", "plant_sim")):
    """Nodes by name, built with ``params[name]`` as parameter overrides."""
    return {
        name: NODE_CLASSES[name](
            context=context, parameter_overrides=overrides(params.get(name, {}))
        )
        for name in names
    }


def spin_until(executor, condition, timeout: float) -> bool:
    """Spin until condition() is true or ``timeout`` wall seconds pass; returns condition()."""
    deadline = time.monotonic() + timeout
    while not condition() and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
    return condition()


def executor_with(context, nodes, kind="events"):
    executor = make_executor(kind, context)
    for node in nodes:
        executor.add_node(node)
    return executor
