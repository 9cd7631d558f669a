"""The package's layers: imports point down, no circles, no oversized modules.

Layers, bottom to top (docs/design.md): config -> sim -> control, planning -> envs,
scenarios -> policies -> evaluation -> training -> benchmarking -> cli. A module may import
its own layer and the layers below, never above, lazily inside a function or not. The
package faces that gather names from several layers (``swarm_env/__init__.py``,
``swarm_env/rllib.py``, ``swarm_env/swarm_v0.py``) are exempt, and nothing inside the
package imports them.

The command-line scripts (``agents/``, ``baselines/``, ``bench/``, ``tools/``) sit above
the package: they may import any of its layers and faces, the package never imports them,
and they do not import each other (what two scripts share lives in the package); no module
over 450 lines there either.
"""

import ast
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import SCRIPT_FOLDERS, script_paths

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "swarm_env"
LAYERS = {
    "swarm_env._version": 0, "swarm_env.config": 0, "swarm_env.parameters": 0,
    "swarm_env.comm_config": 0, "swarm_env.config_docs": 0,
    "swarm_env.validation": 0,
    "swarm_env.sim": 1,
    "swarm_env.control": 2, "swarm_env.planning": 2,
    "swarm_env.envs": 3, "swarm_env.scenarios": 3,
    "swarm_env.policies": 4,
    "swarm_env.evaluation": 5,
    "swarm_env.training": 6,
    "swarm_env.benchmarking": 7,  # the benchmarks behind bench/ (BenchMARL trains)
    "swarm_env.cli": 8,  # the scripts' helpers: nothing in the package imports them
}
FACES = {"swarm_env", "swarm_env.rllib", "swarm_env.swarm_v0", "swarm_env.torchrl",
         "swarm_env.benchmarl", "swarm_env.benchmarl.__main__"}
MAX_LINES = 450


def _modules() -> dict[str, Path]:
    out = {}
    for path in PACKAGE.rglob("*.py"):
        parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        out[name] = path
    return out


MODULES = _modules()


def _imports(path: Path, name: str) -> set[str]:
    """swarm_env modules imported anywhere in the file (top level or inside functions)."""
    found = set()
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                base = ".".join(package.split(".")[:len(package.split(".")) - node.level + 1]
                                + ([base] if base else []))
            subs = [f"{base}.{alias.name}" for alias in node.names]
            # ``from package import module`` depends on the module, not the package's init
            names = [s for s in subs if s in MODULES] or [base]
        else:
            continue
        found.update(n for n in names if n in MODULES)
    ancestors = {".".join(name.split(".")[:k]) for k in range(1, name.count(".") + 1)}
    # importing a module initialises its ancestors anyway; a face named outright
    # (``import swarm_env``, ``from swarm_env import parallel_env``) still counts
    return found - {name} - (ancestors - FACES)


def _layer(module: str) -> int | None:
    for prefix, rank in sorted(LAYERS.items(), key=lambda kv: -len(kv[0])):
        if module == prefix or module.startswith(prefix + "."):
            return rank
    return None


GRAPH = {name: _imports(path, name) for name, path in MODULES.items()}


def test_every_module_has_a_layer():
    assert [m for m in MODULES if m not in FACES and _layer(m) is None] == []


@pytest.mark.parametrize("module", sorted(m for m in MODULES if m not in FACES))
def test_imports_point_down(module):
    up = [dep for dep in GRAPH[module] if dep in FACES or _layer(dep) > _layer(module)]
    assert up == [], f"{module} imports from a higher layer or a package face: {up}"


def test_no_import_circle():
    inner = {m: {d for d in deps if d not in FACES} for m, deps in GRAPH.items()
             if m not in FACES}
    state: dict[str, int] = {}

    def visit(node, path):
        state[node] = 1
        for dep in inner.get(node, ()):
            if state.get(dep) == 1:
                pytest.fail(f"import circle: {' -> '.join(path + [node, dep])}")
            if dep not in state:
                visit(dep, path + [node])
        state[node] = 2

    for node in inner:
        if node not in state:
            visit(node, [])


def test_the_training_libraries_do_not_import_each_other():
    """training/sb3, training/rllib and training/benchmarl share only training/distribution."""
    libraries = ("sb3", "rllib", "benchmarl")

    def library(module):
        parts = module.split(".")
        return parts[2] if parts[:2] == ["swarm_env", "training"] and len(parts) > 2 \
            and parts[2] in libraries else None

    crossing = {m: sorted(d for d in deps if library(d) not in (None, library(m)))
                for m, deps in GRAPH.items() if library(m)}
    assert {m: d for m, d in crossing.items() if d} == {}


def test_no_module_is_oversized():
    sizes = {m: len(p.read_text().splitlines()) for m, p in MODULES.items()}
    assert {m: n for m, n in sizes.items() if n > MAX_LINES} == {}


@pytest.mark.parametrize("module", ["swarm_env.validation", "swarm_env.config",
                                    "swarm_env.training.distribution",
                                    "swarm_env.training.sb3.config",
                                    "swarm_env.training.benchmarl.tasks"])
def test_lower_modules_import_without_stable_baselines3_or_torch(module):
    code = ("import sys\n"
            "for name in ('stable_baselines3', 'torch'):\n"
            "    sys.modules[name] = None  # importing it raises ImportError\n"
            f"import {module}\n")
    proc = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr


def test_validation_imports_only_numpy_and_the_standard_library():
    tree = ast.parse((PACKAGE / "validation.py").read_text())
    roots = {(n.module or "").split(".")[0] for n in ast.walk(tree)
             if isinstance(n, ast.ImportFrom)}
    roots |= {a.name.split(".")[0] for n in ast.walk(tree) if isinstance(n, ast.Import)
              for a in n.names}
    assert roots - {"__future__"} <= set(sys.stdlib_module_names) | {"numpy"}


SCRIPTS = script_paths()
SCRIPT_NAMES = {Path(p).stem for p in SCRIPTS} | set(SCRIPT_FOLDERS)


def _outside_imports(path: Path) -> list[str]:
    """What ``path`` reaches outside the installed packages: imports of a script (by its
    module name or folder), ``sys.path`` edits and modules loaded from a file path."""
    found = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found += [a.name for a in node.names if a.name.split(".")[0] in SCRIPT_NAMES]
        elif isinstance(node, ast.ImportFrom) and not node.level and node.module:
            if node.module.split(".")[0] in SCRIPT_NAMES:
                found.append(node.module)
        elif isinstance(node, ast.Attribute) and isinstance(node.value, ast.Attribute) and \
                isinstance(node.value.value, ast.Name) and node.value.value.id == "sys" and \
                node.value.attr == "path":
            found.append(f"sys.path.{node.attr}")
        elif isinstance(node, ast.Attribute) and node.attr in ("spec_from_file_location",
                                                               "run_path", "SourceFileLoader"):
            found.append(node.attr)
    return found


def test_scripts_exist():
    assert {Path(p).parts[0] for p in SCRIPTS} == set(SCRIPT_FOLDERS)


@pytest.mark.parametrize("script", SCRIPTS)
def test_a_script_imports_no_other_script(script):
    """Scripts share code through the package only: no script imports another, edits
    sys.path or loads a module from a file path."""
    assert _outside_imports(ROOT / script) == []


def test_the_package_never_imports_a_script():
    found = {m: _outside_imports(p) for m, p in MODULES.items()}
    assert {m: f for m, f in found.items() if f} == {}


def test_no_script_is_oversized():
    sizes = {p: len((ROOT / p).read_text().splitlines()) for p in SCRIPTS}
    assert {p: n for p, n in sizes.items() if n > MAX_LINES} == {}
