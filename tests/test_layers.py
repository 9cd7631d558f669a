"""The package's layers: an import may only point down (config/validation -> sim ->
control -> planning -> envs -> policies -> experiments), lazy imports included."""

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "swarm_env"

# rank of each top-level part of swarm_env; equal ranks may import each other
LAYERS = {
    "validation": 0, "config": 1, "sim": 2, "control": 3, "planning": 4, "scenarios": 4,
    "envs": 5, "__init__": 5,  # the package facade re-exports config, sim and envs only
    "policies": 6, "experiments": 7, "rllib": 8,
}


def _part(module: str) -> str:
    parts = module.split(".")
    return "__init__" if len(parts) == 1 else parts[1]


def _imports():
    for path in sorted(PACKAGE.rglob("*.py")):
        module = ".".join(path.relative_to(ROOT).with_suffix("").parts)
        for node in ast.walk(ast.parse(path.read_text())):
            names = []
            if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                names = [node.module]
            elif isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            for name in names:
                if name == "swarm_env" or name.startswith("swarm_env."):
                    yield module, name, node.lineno


def test_every_module_belongs_to_a_layer():
    parts = {_part(".".join(p.relative_to(ROOT).with_suffix("").parts))
             for p in PACKAGE.rglob("*.py")}
    assert parts <= set(LAYERS), parts - set(LAYERS)


def test_imports_only_point_down():
    upward = [f"{src}:{line} imports {dst}" for src, dst, line in _imports()
              if LAYERS[_part(dst)] > LAYERS[_part(src.removesuffix(".__init__"))]]
    assert not upward, "\n".join(upward)


def test_policies_do_not_import_experiments():
    found = [(s, d) for s, d, _ in _imports()
             if _part(s) == "policies" and _part(d) == "experiments"]
    assert not found


@pytest.mark.parametrize("module", ["swarm_env.validation", "swarm_env.config",
                                    "swarm_env.experiments.train_config"])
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
