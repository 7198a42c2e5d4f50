"""What both ROS 2 nodes share: discovery kept on this machine unless the environment says otherwise, the
Hydra configs from ROS parameters, numeric parameters, the topics' QoS, the executor, a node's main loop,
and the CPU time its loops cost."""

from __future__ import annotations

import logging
import os
import shlex
from collections.abc import Callable, MutableMapping

from quadsbs.config import Config, load_config
from quadsbs.threads import process_seconds, tree_seconds
from quadsbs.validation import ConfigError, finite, one_of, require

log = logging.getLogger("quadsbs")

DISCOVERY_VARIABLES = ("ROS_AUTOMATIC_DISCOVERY_RANGE", "ROS_LOCALHOST_ONLY", "ROS_STATIC_PEERS")
EXECUTORS = ("events", "single_threaded")


def localhost_discovery(environ: MutableMapping[str, str] = os.environ) -> dict[str, str]:
    """Keep DDS discovery on this machine unless ``environ`` already chooses a range (a sourced ROS 2 setup
    with ``ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET`` for a robot on the network, say); returns what it set.
    Must run before ``rclpy.init``: without it DDS multicasts beyond the machine."""
    if any(name in environ for name in DISCOVERY_VARIABLES):
        return {}
    environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    return {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}


def config_from_parameters(node, defaults: dict[str, str]) -> Config:
    """The composed config from the node's parameters: one per config group named in ``defaults``
    (``robot``, ``controller``, ...) and ``overrides``, a string of Hydra overrides
    (``"controller.num_samples=1000 terrain=stairs"``), checked by the same classes as the command line."""
    groups = {name: node.declare_parameter(name, value).value for name, value in defaults.items()}
    overrides = shlex.split(node.declare_parameter("overrides", "").value)
    return load_config([f"{name}={value}" for name, value in groups.items()] + overrides)


def number_parameter(node, name: str, default: float, positive: bool = True) -> float:
    """A finite float parameter, above 0 (``positive``) or at least 0; an integer is taken as well
    (``-p duration:=10`` as ``10.0``). Anything else is refused naming the parameter."""
    from rcl_interfaces.msg import ParameterDescriptor

    value = node.declare_parameter(name, default, ParameterDescriptor(dynamic_typing=True)).value
    number = isinstance(value, int | float) and not isinstance(value, bool) and finite(value)
    require(number, name, "must be a finite number", value)
    require(value > 0 if positive else value >= 0, name, "must be positive" if positive else "must be >= 0", value)
    return float(value)


def choice_parameter(node, name: str, default: str, choices: tuple[str, ...]) -> str:
    """A string parameter that must be one of ``choices``; a typo is refused listing them."""
    value = node.declare_parameter(name, default).value
    one_of(value, name, choices)
    return value


def make_executor(node, kind: str):
    """One executor for the node's whole run, of ``kind`` (the ``executor`` parameter, one of
    ``EXECUTORS``): ``single_threaded`` (rclpy's Python executor) or ``events`` (rclpy's experimental
    EventsExecutor, which dispatches callbacks in C++: less CPU time per message; docs/results_ros.md, "ROS 2
    nodes"). Spin it with ``spin_once`` in a loop: the EventsExecutor's ``spin()`` ran none of the
    controller node's callbacks here (rclpy 9.1.2; test_ros.py)."""
    if kind == "events":
        from rclpy.experimental import EventsExecutor

        executor = EventsExecutor()
    else:
        from rclpy.executors import SingleThreadedExecutor

        executor = SingleThreadedExecutor()
    executor.add_node(node)
    return executor


def sensor_qos():
    """Best effort, latest few: matches a reliable or a best-effort publisher (an IMU driver's, say)."""
    from rclpy.qos import qos_profile_sensor_data

    return qos_profile_sensor_data


def run_node(make: Callable[[], object]) -> None:
    """``rclpy.init``, build the node with ``make`` (a ConfigError ends the process with status 2, the
    message logged), ``node.run()`` until it returns, Ctrl-C or shutdown, ``node.finish()`` however it
    ended (what it writes at exit), then clean up."""
    changed = localhost_discovery()
    import rclpy
    from rclpy.executors import ExternalShutdownException

    logging.basicConfig(level=logging.INFO, format="[%(asctime)s][%(name)s][%(levelname)s] - %(message)s")
    rclpy.init()
    node = None
    try:
        node = make()
        range_ = os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE", "as the environment sets it")
        node.get_logger().info(f"discovery range: {range_}" + (" (set by quadsbs)" if changed else ""))
        try:
            node.run()
        finally:
            node.finish()
    except ConfigError as error:
        log.error("invalid configuration: %s", error)
        raise SystemExit(2) from None
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()


class CpuMeter:
    """CPU time spent by this process (its loop, its DDS threads) and by its child processes (the MPC's helper
    process) since :meth:`start`, from ``/proc``: what each loop costs a tick, whatever the wall clock did."""

    def __init__(self):
        self._start: tuple[float, float] | None = None

    @staticmethod
    def _now() -> tuple[float, float]:
        own = process_seconds()
        return own, tree_seconds() - own

    def start(self) -> None:
        if self._start is None and os.path.exists("/proc/self/stat"):
            self._start = self._now()

    @property
    def started(self) -> bool:
        return self._start is not None

    def per(self, own_count: int, children_count: int = 0) -> tuple[float | None, float | None]:
        """Milliseconds of CPU per event: this process's per ``own_count`` events (ticks, steps), its
        children's per ``children_count`` (solves); None where nothing was measured."""
        if self._start is None:
            return None, None
        own, children = (now - then for now, then in zip(self._now(), self._start, strict=True))
        return (1e3 * own / own_count if own_count else None,
                1e3 * children / children_count if children_count and children > 0 else None)
