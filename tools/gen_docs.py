"""Write the docs' reference tables and the generated config files from the code, so they
cannot drift.

    python tools/gen_docs.py           # rewrite the stale generated blocks and files
    python tools/gen_docs.py --check   # exit 1 if one is stale (the tests do)

A generated block sits between ``<!-- generated: NAME -->`` and ``<!-- end generated -->``
in a Markdown file; NAME is a key of :func:`tables`. A generated file is written whole
(:func:`generated_files`): the BenchMARL task ``swarm/train``'s yaml, from the training
distribution, and one task yaml per named scenario.
"""

from __future__ import annotations

import dataclasses
import re
import sys
from pathlib import Path

from swarm_env.cli import ArgumentParser
from swarm_env.config import (
    COMM_FIELD_DOCS,
    FIELD_DOCS,
    FIELD_RULES,
    JAM_FIELD_DOCS,
    RANGES,
    TARGETING,
    CommConfig,
    EnvConfig,
    JamEvent,
    make_config,
)
from swarm_env.scenarios import COMM_SCENARIOS, SCENARIOS
from swarm_env.sim.engine import EPISODE_METRICS, STEP_METRICS
from swarm_env.sim.geometry import GEOMETRY_FIELDS
from swarm_env.sim.local_observation import LOCAL_OBSERVATION_LAYOUT
from swarm_env.sim.observation import (
    DECODED_STATE,
    OBSERVATION_LAYOUT,
    STATE_GLOBAL_LAYOUT,
    STATE_MASKS,
    STATE_UAV_LAYOUT,
)
from swarm_env.sim.reward import REWARD_DESCRIPTIONS, REWARD_TERMS
from swarm_env.training.benchmarl.recipe import CONFIG_FILES, config_yaml
from swarm_env.training.benchmarl.tasks import (
    COMM_TASKS,
    TASK_YAML_DIR,
    TRAIN_TASK_YAML,
    repair_task_yaml,
    scenario_task_yaml,
    train_task_yaml,
)
from swarm_env.training.distribution import REPAIR_TASKS

ROOT = Path(__file__).resolve().parents[1]
CONF_DIR = Path(TASK_YAML_DIR).parents[1]  # swarm_env/benchmarl/conf

BLOCK = re.compile(r"(<!-- generated: (\w+) -->\n)(.*?)(<!-- end generated -->)", re.S)


def _table(header: tuple[str, ...], rows) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines) + "\n"


def _layout(layout) -> list[tuple]:
    rows, start = [], 0
    for name, size, meaning in layout:
        index = f"{start}" if size == 1 else f"{start}-{start + size - 1}"
        rows.append((index, f"`{name}`", size, meaning))
        start += size
    return rows


_KEYWORD = {"reward": "reward_weights", "quad": "quadrotor", "attitude": "attitude_gains"}
_NESTED = ("strikes", "comm", "reward", "quad", "attitude")


def _rule(key: str, name: str) -> str:
    """The range of a config field and its rules with other fields (FIELD_RULES)."""
    parts = [str(RANGES[key])] if key in RANGES else []
    if name in FIELD_RULES:
        parts.append(FIELD_RULES[name])
    return "; ".join(parts)


def _config_rows() -> list[tuple]:
    defaults = EnvConfig()
    rows = []
    for f in dataclasses.fields(EnvConfig):
        key = f"EnvConfig.{f.name}"
        rows.append((f"`{_KEYWORD.get(f.name, f.name)}`",
                     "see below" if f.name in _NESTED else f"`{getattr(defaults, f.name)!r}`",
                     _rule(key, f.name), FIELD_DOCS[f.name]))
    return rows


def _field_rows(cls, docs: dict[str, str]) -> list[tuple]:
    """Field, default ('required' if none), accepted range, meaning of each field of a
    nested dataclass."""
    rows = []
    for f in dataclasses.fields(cls):
        key = f"{cls.__name__}.{f.name}"
        default = "required" if f.default is dataclasses.MISSING else f"`{f.default!r}`"
        rows.append((f"`{f.name}`", default, str(RANGES[key]) if key in RANGES else "",
                     docs[f.name]))
    return rows


def tables() -> dict[str, str]:
    """Markdown of every generated block, by name."""
    reward = make_config().reward
    return {
        "observation": _table(("index", "name", "size", "meaning"),
                              _layout(OBSERVATION_LAYOUT)),
        "observation_local": _table(("index", "name", "size", "meaning"),
                                    _layout(LOCAL_OBSERVATION_LAYOUT)),
        "comm": _table(("field", "default", "accepted", "meaning"),
                       _field_rows(CommConfig, COMM_FIELD_DOCS)),
        "jamming": _table(("field", "default", "accepted", "meaning"),
                          _field_rows(JamEvent, JAM_FIELD_DOCS)),
        "state_uav": _table(("index in block", "name", "size", "meaning"),
                            _layout(STATE_UAV_LAYOUT)),
        "state_global": _table(("global index", "name", "size", "meaning"),
                               _layout(STATE_GLOBAL_LAYOUT)),
        "state_masks": _table(("after the UAV blocks", "meaning"),
                              [(f"`{k}`", m) for k, m in STATE_MASKS]),
        "decoded_state": _table(("key", "shape, unit", "meaning"),
                                [(f"`{k}`", s, m) for k, s, m in DECODED_STATE]),
        "reward": _table(("term", "default weight", "value"),
                         [(f"`{k}`", getattr(reward, k), REWARD_DESCRIPTIONS[k])
                          for k in REWARD_TERMS]),
        "step_metrics": _table(("key", "unit", "meaning"),
                               [(f"`{k}`", u, m) for k, u, m in STEP_METRICS]),
        "episode_metrics": _table(("key", "unit", "meaning"),
                                  [(f"`{k}`", u, m) for k, u, m in EPISODE_METRICS]),
        "geometry": _table(("field", "shape", "meaning"),
                           [(f"`{k}`", "(" + ", ".join(s) + ")", m)
                            for k, s, _, m in GEOMETRY_FIELDS]),
        "config": _table(("argument", "default", "accepted", "meaning"), _config_rows()),
        "scenarios": _table(("scenario", "length on 6 x 6 (s)", "strikes"),
                            [(f"`{s.name}`", f"{s.duration:g}", s.description)
                             for s in SCENARIOS.values()]),
        "comm_scenarios": _table(("scenario", "length on 6 x 6 (s)", "strikes and links"),
                                 [(f"`{s.name}`", f"{s.duration:g}", s.description)
                                  for s in COMM_SCENARIOS.values()]),
        "targeting": _table(("targeting", "victims"),
                            [(f"`{name}`", text) for name, text in TARGETING.items()]),
    }


def render(text: str, generated: dict[str, str]) -> str:
    """``text`` with every generated block replaced by its current table."""
    def fill(match):
        name = match.group(2)
        if name not in generated:
            raise KeyError(f"unknown generated block {name!r}")
        return match.group(1) + generated[name] + match.group(4)
    return BLOCK.sub(fill, text)


def generated_files() -> dict[Path, str]:
    """The files written whole from the code: path -> text."""
    return {ROOT / TRAIN_TASK_YAML: train_task_yaml(),
            **{ROOT / TASK_YAML_DIR / f"{name}.yaml": scenario_task_yaml(name)
               for name in SCENARIOS},
            **{ROOT / TASK_YAML_DIR / f"{task}.yaml": scenario_task_yaml(name, task)
               for task, name in COMM_TASKS.items()},
            **{ROOT / TASK_YAML_DIR / f"{name}.yaml": repair_task_yaml(name)
               for name in REPAIR_TASKS},
            **{ROOT / CONF_DIR / path: config_yaml(part) for part, path in CONFIG_FILES.items()}}


def current_texts() -> dict[Path, str]:
    """Every Markdown file with generated blocks and every generated file: path -> the text
    it should have."""
    generated = tables()
    texts = {p: render(p.read_text(), generated)
             for p in sorted((ROOT / "docs").glob("**/*.md"))}
    return {**texts, **generated_files()}


def stale_files(texts: dict[Path, str] | None = None) -> list[Path]:
    """The files whose text differs from what the code generates (``texts``: from
    :func:`current_texts`)."""
    texts = current_texts() if texts is None else texts
    return [p for p, text in texts.items() if not p.is_file() or p.read_text() != text]


def build_parser() -> ArgumentParser:
    """The command line (``--help``)."""
    parser = ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="only report stale files")
    return parser


def main(argv=None) -> int:
    """Rewrite the stale generated blocks and files (``--check``: only list them);
    returns the exit status."""
    args = build_parser().parse_args(argv)
    texts = current_texts()
    stale = stale_files(texts)
    if args.check:
        for path in stale:
            print(f"stale: {path.relative_to(ROOT)} (run python tools/gen_docs.py)")
        return 1 if stale else 0
    for path in stale:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(texts[path])
        print(f"updated {path.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
