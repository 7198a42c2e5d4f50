"""The layers hold: no module imports from a layer above its own, the torch side loads without the
simulator and the rigid-body library, and only the ROS nodes import ROS."""

import ast
import subprocess
import sys
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parent.parent / "quadsbs"

# Lowest first; a module may import its own layer and the ones below. Longest prefix wins.
LAYERS = {
    "quadsbs.constants": 0, "quadsbs.validation": 0, "quadsbs.geometry": 0, "quadsbs.plane": 0, "quadsbs.state": 0,
    "quadsbs.schedule": 0, "quadsbs.files": 0, "quadsbs.threads": 0, "quadsbs.motors": 0, "quadsbs.units": 0,
    "quadsbs.jit": 0,
    "quadsbs.dynamics": 1, "quadsbs.gait": 1, "quadsbs.robots": 1,
    "quadsbs.legs": 2, "quadsbs.ground": 2, "quadsbs.mpc": 2, "quadsbs.sim": 2, "quadsbs.estimation": 2,
    "quadsbs.config": 3,
    "quadsbs.control": 4,
    "quadsbs.experiments": 5, "quadsbs.ros": 5, "quadsbs.run": 5, "quadsbs.evaluate": 5, "quadsbs.bench": 5,
    "quadsbs.tune": 5, "quadsbs.kernels": 5, "quadsbs.unitree": 5, "quadsbs.report": 5,
    "quadsbs": 6,
}


def layer(module: str) -> int:
    prefix = max((p for p in LAYERS if module == p or module.startswith(p + ".")), key=len)
    return LAYERS[prefix]


def module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def runtime_imports(tree: ast.AST):
    """quadsbs modules imported anywhere in the file except under ``if TYPE_CHECKING:``."""
    skip = {id(node) for guard in ast.walk(tree) if isinstance(guard, ast.If)
            and getattr(guard.test, "id", None) == "TYPE_CHECKING" for node in ast.walk(guard)}
    for node in ast.walk(tree):
        if id(node) in skip:
            continue
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("quadsbs"):
            yield node.lineno, node.module
        elif isinstance(node, ast.Import):
            yield from ((node.lineno, a.name) for a in node.names if a.name.startswith("quadsbs"))


MODULES = sorted(PACKAGE.rglob("*.py"))


@pytest.mark.parametrize("path", MODULES, ids=[module_name(p) for p in MODULES])
def test_no_module_imports_a_layer_above_its_own(path):
    name = module_name(path)
    upward = [f"line {line}: {imported} (layer {layer(imported)})"
              for line, imported in runtime_imports(ast.parse(path.read_text()))
              if layer(imported) > layer(name)]
    assert not upward, f"{name} (layer {layer(name)}) imports from above: {upward}"


def test_every_module_has_a_layer():
    assert all(any(module_name(p) == q or module_name(p).startswith(q + ".") for q in LAYERS) for p in MODULES)


@pytest.mark.parametrize("module", ["quadsbs.dynamics.srbd", "quadsbs.mpc.sampling", "quadsbs.mpc.registry"])
def test_the_torch_rollout_and_the_mpcs_load_without_mujoco_or_pinocchio(module):
    code = (f"import sys, {module}; heavy = [m for m in ('mujoco', 'pinocchio') if m in sys.modules]; "
            "print(','.join(heavy))")
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    assert run.stdout.strip() == "", f"{module} loads {run.stdout.strip()}"


ROS_PACKAGES = {"rclpy", "std_msgs", "sensor_msgs", "geometry_msgs", "nav_msgs", "diagnostic_msgs", "rosgraph_msgs",
                "builtin_interfaces"}


@pytest.mark.parametrize(("home", "packages"), [("quadsbs.ros", ROS_PACKAGES),
                                                ("quadsbs.unitree", {"unitree_sdk2py", "cyclonedds"})])
def test_only_the_ros_nodes_import_ros_and_only_the_unitree_bridge_its_sdk(home, packages):
    """``quadsbs[ros]`` and ``quadsbs[unitree]`` are optional: outside ``quadsbs.ros`` no module imports rclpy
    or a message package, outside ``quadsbs.unitree`` none Unitree's SDK or its DDS."""
    found = []
    for path in MODULES:
        if module_name(path).startswith(home):
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.module:
                names = [node.module]
            elif isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            else:
                continue
            found += [f"{module_name(path)} line {node.lineno}: {n}" for n in names if n.split(".")[0] in packages]
    assert not found, found


def test_the_public_api():
    import quadsbs

    for name in quadsbs.__all__:
        assert getattr(quadsbs, name).__name__ == name
    with pytest.raises(AttributeError):
        quadsbs.no_such_name  # noqa: B018


def test_the_planner_has_one_path_whatever_the_gait_adaptation():
    """Gait adaptation is one component (``gait_adaptation.py``): the planner never asks for it."""
    tree = ast.parse((PACKAGE / "mpc" / "sampling" / "planner.py").read_text())
    tests = [ast.unparse(node.test) for node in ast.walk(tree) if isinstance(node, ast.If | ast.IfExp | ast.While)]
    branches = [test for test in tests if any(word in test for word in ("gait", "frequenc", "strata", "optimizers"))]
    assert not branches, branches


def test_no_import_circle():
    """Imports anywhere in a module (inside functions and for type checking included) form no cycle: a
    function-level import is a dependency all the same."""
    names = {module_name(path): path for path in MODULES}

    def imports(path: Path) -> set[str]:
        statements = list(ast.walk(ast.parse(path.read_text())))
        found = {n.module for n in statements if isinstance(n, ast.ImportFrom) and n.module}
        found |= {a.name for n in statements if isinstance(n, ast.Import) for a in n.names}
        return {name for name in found if name in names and name != module_name(path)}

    graph = {name: imports(path) for name, path in names.items()}
    state: dict[str, int] = {}  # 1: on the current path, 2: done

    def visit(name: str, path: list[str]) -> None:
        state[name] = 1
        for imported in sorted(graph[name]):
            assert state.get(imported) != 1, f"import circle: {' -> '.join([*path, name, imported])}"
            if imported not in state:
                visit(imported, [*path, name])
        state[name] = 2

    for name in sorted(graph):
        if name not in state:
            visit(name, [])


def test_the_controllers_tick_asks_no_stage_whether_it_is_on():
    """``compute_torques`` loops over the stages the config switched on (``control/stages.py``): at most 30
    lines, and its branches are on this tick's values (a refused sample, a solve that finished), none on the
    controller's parts."""
    tree = ast.parse((PACKAGE / "control" / "locomotion.py").read_text())
    tick = next(node for node in ast.walk(tree) if isinstance(node, ast.FunctionDef) and node.name == "compute_torques")
    assert tick.end_lineno - tick.lineno + 1 <= 30
    branches = [ast.unparse(node.test) for node in ast.walk(tick) if isinstance(node, ast.If | ast.IfExp)]
    assert branches and not [test for test in branches if "self" in test], branches


# What only the plant (``sim/plant.py``) and the state source (``estimation/source.py``) do: episodes, the ROS 2
# nodes and the Unitree bridge and simulator go through them.
_ONE_PLACE = {"sim/plant.py": r"\.termination\(\)|disturbance\.wrench\(|\.drive\(|sensors\.read\(",
              "estimation/source.py": r"estimator\.(reset|update|start_position)\("}


@pytest.mark.parametrize("home", list(_ONE_PLACE))
def test_one_plant_loop_and_one_state_source(home):
    import re

    found = [f"{path.relative_to(PACKAGE)}:{number}: {line.strip()}" for path in MODULES
             if path.relative_to(PACKAGE).as_posix() != home
             for number, line in enumerate(path.read_text().splitlines(), 1) if re.search(_ONE_PLACE[home], line)]
    assert not found, found


def test_the_architecture_map_names_every_package_and_module():
    text = (PACKAGE.parent / "docs" / "architecture.md").read_text()
    names = {f"{p.name}/" for p in PACKAGE.iterdir() if (p / "__init__.py").exists()} | {
        p.stem for p in PACKAGE.glob("*.py") if p.stem != "__init__"}
    assert not [name for name in sorted(names) if f"`{name}" not in text]


# The composition roots: a group per component, and the run's own few settings beside them.
_LARGE_CONFIGS = {"Config", "EvaluationConfig", "TuneConfig"}


def test_no_config_class_is_a_catch_all():
    """A config class of more than 12 fields is a union of kinds or a bag of groups: split it (one class per
    kind, registered, or a nested group) rather than let it grow."""
    import dataclasses
    import importlib
    import pkgutil

    import quadsbs

    large = set()
    for info in pkgutil.walk_packages(quadsbs.__path__, "quadsbs."):
        try:
            module = importlib.import_module(info.name)
        except ImportError:  # the ROS nodes and the Unitree bridge without their middleware
            continue
        for name, value in vars(module).items():
            if (isinstance(value, type) and dataclasses.is_dataclass(value) and value.__module__ == info.name
                    and name.endswith("Config") and len(dataclasses.fields(value)) > 12):
                large.add(name)
    assert large == _LARGE_CONFIGS
