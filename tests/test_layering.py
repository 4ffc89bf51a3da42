"""The import rules: the env package stands alone, the core below the Gymnasium layer, no
import circles, and ``import massprops_env`` stays light.

The graph is read from the source (every ``import`` statement, at module level or inside a
function), so a lazy import counts as much as a top-level one.
"""

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("massprops_env", "agents", "massprops")


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _project_modules() -> dict[str, Path]:
    return {
        _module_name(path): path
        for package in PACKAGES
        for path in sorted((ROOT / package).rglob("*.py"))
    }


MODULES = _project_modules()


def _imports(path: Path) -> set[str]:
    """Every module ``path`` imports (project modules resolved to the module itself)."""
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            for alias in node.names:
                submodule = f"{node.module}.{alias.name}"
                found.add(submodule if submodule in MODULES else node.module)
    return found


GRAPH = {name: {m for m in _imports(path) if m in MODULES} for name, path in MODULES.items()}
EXTERNAL = {name: _imports(path) for name, path in MODULES.items()}


def test_the_scan_sees_the_project():
    assert {"massprops_env.core.engine.kernel", "agents.train", "massprops.cli"} <= set(MODULES)
    assert "massprops_env.core.estimation.lse" in GRAPH["massprops_env.core.engine.kernel"]
    assert "agents.rollout" in GRAPH["agents.train"]  # a function-level import


@pytest.mark.parametrize("name", sorted(m for m in MODULES if m.startswith("massprops_env")))
def test_no_module_of_the_env_package_imports_agents_or_the_command_line(name):
    above = sorted(m for m in EXTERNAL[name] if m.split(".")[0] in ("agents", "massprops"))
    assert not above, f"{name} imports {above}"


ENV_LIBRARY = {
    "massprops_env",
    "massprops_env.config",
    "massprops_env.env",
    "massprops_env.vector_env",
    "massprops_env.sb3",
    "massprops_env.policies",
    "massprops_env.render",
    "massprops_env.plant_files",
    "massprops_env.wrappers",
    "massprops_env.worlds",
}
"""The env library's modules outside its core: the env, its config, its registered worlds,
its adapters and wrappers, its renderer and its plant-file reader (the reproduction, the
benches and the command line with its helpers live in ``massprops``)."""
COMMANDS = (
    "train",
    "evaluate",
    "robustness",
    "sweep",
    "reproduce",
    "bench",
    "benchmark",
    "dataset",
)


def test_the_env_package_holds_the_env_and_its_core_only():
    outside_core = {
        m
        for m in MODULES
        if m.startswith("massprops_env") and not m.startswith("massprops_env.core")
    }
    assert outside_core <= ENV_LIBRARY, sorted(outside_core - ENV_LIBRARY)
    assert {"massprops.reproduce", "massprops.bench.suite", "massprops.bench.envs"} <= set(MODULES)


def test_every_command_lives_in_the_application_and_the_libraries_parse_no_arguments():
    assert {f"massprops.commands.{name}" for name in COMMANDS} <= set(MODULES)
    assert "massprops.arguments" in MODULES and "massprops.progress" in MODULES
    libraries = [m for m in MODULES if m.startswith(("agents", "massprops_env"))]
    libraries += ["massprops.reproduce", "massprops.bench.suite"]
    parsing = sorted(m for m in libraries if "argparse" in EXTERNAL[m])
    assert not parsing, f"{parsing} parse command lines: that belongs in massprops.commands"


@pytest.mark.parametrize("name", sorted(m for m in MODULES if m.startswith("agents")))
def test_agents_do_not_import_the_command_line(name):
    above = sorted(m for m in EXTERNAL[name] if m.split(".")[0] == "massprops")
    assert not above, f"{name} imports {above}"


@pytest.mark.parametrize("name", sorted(m for m in MODULES if m.startswith("massprops_env.core")))
def test_the_core_imports_only_the_core_and_numerical_libraries(name):
    project = {m for m in EXTERNAL[name] if m.split(".")[0] in PACKAGES}
    outside_core = sorted(m for m in project if not m.startswith("massprops_env.core"))
    assert not outside_core, f"{name} imports {outside_core}"
    libraries = {m.split(".")[0] for m in EXTERNAL[name]} - set(PACKAGES)
    assert not libraries & {"gymnasium", "stable_baselines3", "torch", "yaml", "matplotlib"}


ROOMS = {
    "physics": set(),
    "world": {"physics"},
    "information": {"physics", "world"},
    "estimation": {"physics", "world", "information"},
    "engine": {"physics", "world", "information", "estimation"},
}
"""The core's rooms and the rooms each may import (docs/development.md draws them)."""
CORE = "massprops_env.core"


def _room(module: str) -> str | None:
    parts = module.split(".")
    return parts[2] if module.startswith(CORE + ".") and len(parts) > 2 else None


def test_every_core_module_lives_in_a_room():
    loose = sorted(m for m in MODULES if m.startswith(CORE + ".") and _room(m) not in ROOMS)
    assert not loose, f"core modules outside the rooms {sorted(ROOMS)}: {loose}"
    assert {_room(m) for m in MODULES if _room(m)} == set(ROOMS)


@pytest.mark.parametrize("room", sorted(ROOMS))
def test_each_room_states_its_job_in_three_lines(room):
    doc = ast.get_docstring(ast.parse(MODULES[f"{CORE}.{room}"].read_text()))
    assert doc, f"{CORE}.{room} has no docstring"
    assert len(doc.strip().splitlines()) <= 3, doc


@pytest.mark.parametrize("name", sorted(m for m in MODULES if _room(m)))
def test_a_room_imports_only_the_rooms_below_it(name):
    room = _room(name)
    reached = {_room(m) for m in GRAPH[name]} - {None, room}
    assert reached <= ROOMS[room], f"{name} ({room}) imports {sorted(reached - ROOMS[room])}"
    assert CORE not in GRAPH[name], f"{name} imports the core package itself"


def test_the_room_arrows_are_acyclic_and_the_scan_sees_them():
    assert _cycle({room: set(below) for room, below in ROOMS.items()}) is None
    assert "massprops_env.core.world.plants" in GRAPH["massprops_env.core.engine.params"]


def _private_imports(path: Path) -> list[str]:
    found = []
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            if node.module.split(".")[0] not in PACKAGES:
                continue
            found += [
                f"{node.module}.{alias.name}"
                for alias in node.names
                if alias.name.startswith("_") and not alias.name.startswith("__")
            ]
    return found


def test_the_private_name_scan_finds_one(tmp_path):
    source = tmp_path / "m.py"
    source.write_text("from agents.openloop import _hidden, visible\nfrom os import _exit\n")
    assert _private_imports(source) == ["agents.openloop._hidden"]


@pytest.mark.parametrize("name", sorted(MODULES))
def test_no_module_imports_a_private_name_of_another(name):
    private = _private_imports(MODULES[name])
    assert not private, f"{name} imports private names {private}: make them public or move them"


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    state: dict[str, int] = {}  # 1: on the DFS stack, 2: done
    stack: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        stack.append(node)
        for nxt in sorted(graph[node]):
            if state.get(nxt) == 1:
                return [*stack[stack.index(nxt) :], nxt]
            if nxt not in state and (found := visit(nxt)):
                return found
        stack.pop()
        state[node] = 2
        return None

    for node in sorted(graph):
        if node not in state and (found := visit(node)):
            return found
    return None


def test_the_cycle_finder_finds_a_cycle():
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert _cycle({"a": {"b"}, "b": set()}) is None


def test_no_import_circles():
    assert _cycle(GRAPH) is None, " -> ".join(_cycle(GRAPH))


def test_importing_the_env_package_loads_no_torch_sb3_or_numerical_core():
    code = (
        "import sys, massprops_env; "
        "print(','.join(m for m in ('torch', 'stable_baselines3', 'numba', 'agents', 'massprops')"
        " if m in sys.modules))"
    )
    done = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120, cwd=ROOT
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == ""


def test_importing_the_env_package_changes_no_environment_variable():
    code = (
        # Gymnasium's own import sets PYGAME_HIDE_SUPPORT_PROMPT: the claim is about ours.
        "import json, os, gymnasium as gym; before = dict(os.environ); import massprops_env; "
        "gym.make('MassProps/SaferInertia-v0').reset(seed=0); after = dict(os.environ); "
        "print(json.dumps(sorted(k for k in set(before) | set(after) "
        "if before.get(k) != after.get(k))))"
    )
    done = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=300, cwd=ROOT
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "[]"


def _loaded_after(code: str) -> set[str]:
    done = subprocess.run(
        [sys.executable, "-c", code + "; import sys; print(' '.join(sorted(sys.modules)))"],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=ROOT,
    )
    assert done.returncode == 0, done.stderr
    return set(done.stdout.split())


def test_the_readme_commands_need_no_ray(tmp_path):
    """Ray (sweeps, evaluate --ray, RLlib) loads only when asked for: not by the env
    package, the evaluation or a whole ``massprops train`` with the SB3 trainer."""
    assert not {
        m
        for m in _loaded_after("import massprops_env, agents.evaluate")
        if m.split(".")[0] == "ray"
    }
    run = tmp_path / "run"
    code = (
        "from massprops.commands.train import main; main(['--total-timesteps', '512', "
        "'--n-envs', '2', '--quiet', '--evaluate', 'single', '--eval-seeds', '0:2', '--out', "
        f"'{run}'])"
    )
    loaded = _loaded_after(code)
    assert (run / "final_model.zip").exists() and "stable_baselines3" in loaded
    assert not {m for m in loaded if m.split(".")[0] == "ray"}


def test_every_package_of_the_project_ships_in_the_wheel():
    tomllib = pytest.importorskip("tomllib")
    setuptools = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    listed = set(setuptools["packages"])
    found = {
        _module_name(path.parent / "__init__.py")
        for package in PACKAGES
        for path in (ROOT / package).rglob("__init__.py")
    }
    assert found <= listed, sorted(found - listed)
