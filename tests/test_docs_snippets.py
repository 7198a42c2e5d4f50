"""Every Python snippet in README.md and docs/ runs, and every command line there composes. A file's snippets
run in order, in one namespace (a later one uses what an earlier one made), their free names (the state a
user's estimator gives, the time, the loop's condition) bound to the robot standing at rest. Sampling
controllers run eager here, as in the rest of the suite (a cold compile of the kernels takes minutes)."""

import re
from pathlib import Path

import numpy as np
import pytest

from quadsbs import LocomotionController
from quadsbs.config import load_config
from quadsbs.motors import JointCommand
from quadsbs.mpc.sampling import SamplingConfig

ROOT = Path(__file__).resolve().parent.parent
_SNIPPET = re.compile(r"^```python\n(.*?)^```", re.DOTALL | re.MULTILINE)
FILES = sorted(path for path in [ROOT / "README.md", *(ROOT / "docs").glob("*.md")]
               if _SNIPPET.search(path.read_text()))


class _Ticks:
    """A loop condition that holds for three passes (``while running:``)."""

    def __init__(self, passes: int = 3):
        self.left = passes

    def __bool__(self) -> bool:
        self.left -= 1
        return self.left >= 0


def test_the_docs_have_snippets_to_run():
    assert {path.name for path in FILES} >= {"README.md", "integration.md", "usage.md"}


@pytest.mark.parametrize("path", FILES, ids=[path.name for path in FILES])
def test_each_snippet_runs_on_a_robot_standing_at_rest(path, monkeypatch, robot_named):
    create = LocomotionController.create.__func__

    def eager(cls, robot="aliengo", controller="convex_mpc", *args, overrides=(), **kwargs):
        if isinstance(load_config([f"controller={controller}"]).controller, SamplingConfig):
            overrides = [*overrides, "controller.solve.compile=false"]
        return create(cls, robot, controller, *args, overrides=overrides, **kwargs)

    monkeypatch.setattr(LocomotionController, "create", classmethod(eager))
    rest = robot_named("aliengo").nominal_state()  # the snippets' robot
    namespace = {
        "np": np, "t": 0.0, "running": _Ticks(),
        "base_position": rest.base_position, "base_quaternion_wxyz": rest.base_quaternion,
        "base_linear_velocity_world": rest.base_linear_velocity,
        "base_angular_velocity_body": rest.base_angular_velocity,
        "joint_positions": rest.joint_positions, "joint_velocities": rest.joint_velocities,
    }
    for number, snippet in enumerate(_SNIPPET.findall(path.read_text()), start=1):
        exec(compile(snippet, f"{path.name}, snippet {number}", "exec"), namespace)
        if "torques" in namespace:
            torques = namespace.pop("torques")
            assert torques.shape == (12,) and np.isfinite(torques).all(), (path.name, number)
        if "motors" in namespace:
            motors = namespace.pop("motors")
            assert isinstance(motors, JointCommand) and np.isfinite(motors.packed()).all(), (path.name, number)


_COMMAND = re.compile(r"python -m quadsbs\.(run|evaluate|tune)\b((?:\\\n|[^\n`|])*)")
_PLACEHOLDER = re.compile(r"^[A-Z_]+$")  # robot=NAME, controller=C: the reader's choice


def _overrides(words: list[str]) -> list[str] | None:
    """The command line's config overrides, a sweep's first value each; None where it names a placeholder."""
    multirun = "--multirun" in words or "-m" in words
    overrides = []
    for word in words:
        if word in ("&&", ";", "|", ">"):
            break
        key, equals, value = word.partition("=")
        # Options, shell variables, Hydra's own settings and bracketed optional parts are not config.
        if not equals or word.startswith(("-", "[", "hydra")) or "$" in word:
            continue
        if _PLACEHOLDER.match(value):
            return None
        if multirun:  # a sweep's comma list, brackets kept together: its first value
            depth = 0
            for i, char in enumerate(value):
                depth += (char in "[(") - (char in "])")
                if char == "," and depth == 0:
                    value = value[:i]
                    break
        overrides.append(f"{key}={'cpu' if key == 'device' else value}")  # CUDA as the CPU: this checks keys
    return overrides


def test_every_documented_command_line_composes():
    """Each ``python -m quadsbs.run | evaluate | tune`` in README.md and docs/ names keys and groups that
    exist and values the schemas accept (composed as that command would, not run)."""
    import shlex
    import warnings

    from hydra import compose, initialize_config_module

    from quadsbs.config import CONF_MODULE, register_configs, to_config, upgrade_override

    register_configs()
    checked, failed, seen = 0, [], set()
    with initialize_config_module(config_module=CONF_MODULE, version_base=None), warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)  # an old key in an older section is still read
        for path in [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]:
            for match in _COMMAND.finditer(path.read_text()):
                overrides = _overrides(shlex.split(match[2].replace("\\\n", " "), comments=True))
                if overrides is None:
                    continue
                name = {"run": "config", "evaluate": "evaluate", "tune": "tune"}[match[1]]
                if (name, *overrides) in seen:  # the same command again (a table's rows share most)
                    continue
                seen.add((name, *overrides))
                try:
                    to_config(compose(config_name=name, overrides=[upgrade_override(o) for o in overrides]))
                except Exception as error:  # noqa: BLE001 - every failure is listed
                    failed.append(f"{path.name}: {match[0][:100]!r}: {str(error).splitlines()[0]}")
                checked += 1
    assert checked > 80 and not failed, "\n".join(failed)
