"""CLI abuse of every script, generated from the scripts' own parsers: each bad value of
each flag gives one ``error:`` line on stderr and exit status 2, never a traceback
(docs/errors.md).

The cases come from each script's ``build_parser()`` (:func:`cases`): per flag, a
missing value; values of the wrong type, nan/inf and numbers just outside the range of the
ranged number types of ``swarm_env.cli``; an unknown choice; an explicit value for an
on/off flag; for the outputs declared with ``cli.add_output`` a path under a file, a wrong
suffix and a folder where a file belongs (or the reverse); for the inputs declared with
``cli.add_input`` missing, empty, folder and corrupt files; per script an unknown flag and
a stray argument. The flag errors run in process against the parser, the output checks in
process against ``main`` (both in the default suite); with ``-m slow`` the output checks,
the input files, the semantic cases of :data:`SEMANTIC` and one flag error per flag run
as real processes.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import signal
import subprocess
import sys
import zipfile
from dataclasses import dataclass
from pathlib import Path

import pytest
from conftest import ROOT, load_script, script_paths

from swarm_env.cli import ArgumentParser, flag_name, run_cli

BASE = {
    # what a script needs besides the flag under test: required flags, a mode flag, and
    # settings that keep a run short should a bad value get through
    "agents/evaluate.py": {"--quick": [], "--episodes": ["1"], "--scenarios": ["single"],
                           "--methods": ["ccc"], "--no-progress": []},
    "agents/seed_table.py": {"--learned": ["{report}"], "--baselines": ["{report}"]},
    "agents/collisions.py": {"--scenarios": ["single"], "--episodes": ["1"]},
    "agents/train_ppo.py": {"--output": ["{tmp}/run"], "--timesteps": ["1000"],
                            "--num-swarms": ["1"], "--no-progress": []},
    "agents/marl_benchmark.py": {"--out": ["{tmp}/marl"], "--no-progress": []},
    "baselines/ccc_policy.py": {"--eval": [], "--scenario": ["single"], "--no-progress": []},
    "baselines/compare.py": {"--quick": [], "--methods": ["ccc"], "--scenarios": ["single"],
                             "--no-progress": []},
    "bench/bench_env.py": {"--quick": [], "--no-peers": []},
    "bench/bench_marl.py": {"--quick": []},
    "bench/bench_rllib.py": {"--quick": [], "--runners": ["0"]},
    "bench/bench_torch.py": {"--quick": []},
    "bench/collocation_scaling.py": {"--sizes": ["3"], "--solvers": ["SLSQP"]},
    "tools/shift_sweep.py": {"--episodes": ["1"], "--scenarios": ["single"]},
}
SEMANTIC = [
    # rules between flags and values only the script (or the library) can judge
    ("baselines/ccc_policy.py", ["--scenario", "single"], "--eval"),
    ("baselines/ccc_policy.py", ["--eval", "--control-dt", "0.015"], "control"),
    ("bench/bench_env.py", ["--update-record", "--output", "{tmp}/x.md"], "--update-record"),
    ("bench/bench_torch.py", ["--device", "tpu", "--quick"], "--device"),
    ("bench/bench_torch.py", ["--device", "cpu:0", "--quick"], "--device"),
    ("bench/bench_marl.py", ["--update-record", "--output", "{tmp}/x.md"], "--update-record"),
    ("bench/bench_marl.py", ["--recipes", "--quick", "--steps", "5"], "--recipes"),
    ("agents/train_ppo.py", ["--output", "{tmp}/run", "--shift-setting", "brake_accel=3"],
     "shift"),
    ("agents/train_ppo.py", ["--output", "{tmp}/run", "--action-layer", "shift",
                             "--shift-setting", "brake_accel=-1"], "brake_accel"),
    ("agents/train_rllib.py", ["--env-kwargs", '{"spacing": -1}'], "spacing"),
    ("agents/train_rllib.py", ["--evaluate", "{text}", "--iterations", "2"], "--iterations"),
    ("agents/train_rllib.py", ["--episodes", "3"], "--episodes"),
    ("agents/train_rllib.py", ["--address", "127.0.0.1:1", "--output", "{tmp}/rl"],
     "127.0.0.1:1"),
    ("agents/train_rllib.py", ["--address", "nohost", "--output", "{tmp}/rl"], "--address"),
    ("agents/marl_benchmark.py", ["--out", "{tmp}/m", "--frames", "1000",
                                  "--frames-per-batch", "300"], "frames"),
    ("agents/marl_benchmark.py", ["--out", "{tmp}/m", "--seeds", "1", "1"], "distinct"),
    ("agents/evaluate.py", ["--algo", "A2C", "--model",
                            str(ROOT / "agents/models/ppo_repair.zip"), "--quick",
                            "--episodes", "1", "--scenarios", "single"], "A2C"),
    ("agents/seed_table.py", ["--learned", "{text}", "--baselines", "{text}"], "text.json"),
    # issue 25: input files of another script, nested past the JSON parser, bad weights
    ("agents/seed_table.py", ["--learned", "{report}", "--baselines", "{ccc_report}"],
     "ccc_report.json"),
    ("agents/seed_table.py", ["--learned", "{nested}", "--baselines", "{report}"],
     "nested.json"),
    ("agents/evaluate.py", ["--model", "{nested_model}", "--quick", "--episodes", "1",
                            "--scenarios", "single", "--methods", "ccc"], "model.json"),
    ("agents/train_ppo.py", ["--output", "{tmp}/run", "--timesteps", "1000", "--num-swarms",
                             "1", "--no-progress", "--resume", "{garbage}"], "garbage.zip"),
    ("tools/shift_sweep.py", ["--settings", "{not json"], "--settings"),
    ("tools/shift_sweep.py", ["--settings", '{"nope": 1}'], "nope"),
    ("tools/shift_sweep.py", ["--settings", '{"brake_accel": -1}'], "brake_accel"),
    ("tools/shift_sweep.py", ["--settings", "[1]"], "--settings"),
]
UNDER_A_FILE = "{file}/sub"
SCRIPTS = script_paths()


@dataclass(frozen=True)
class Case:
    """One bad command line of ``script``; ``names``: a word the error line must hold;
    ``stage``: ``parse`` (argparse rejects it), ``output`` (the output check before the
    work rejects it), ``run`` (only a real run shows it)."""

    script: str
    argv: tuple[str, ...]
    names: str
    stage: str

    @property
    def id(self) -> str:
        return f"{self.script} {' '.join(self.argv)}"[:120]


def _bad_numbers(kind: type, low: float, strict: bool, high: float | None) -> list[str]:
    """Texts a ranged number type must refuse: not a number, not finite, just outside."""
    texts = ["x", ""]
    texts += ["1.5", "1e3"] if kind is int else ["nan", "inf", "-inf"]
    below = low if strict else (low - 1 if kind is int else low - 1e-3)
    texts.append(repr(below) if kind is float else str(int(below)))
    if high is not None:
        texts.append(str(int(high) + 1) if kind is int else repr(high + 1e-3 * max(1, high)))
    return texts


def _bad_values(action: argparse.Action) -> list[str]:
    """Texts the flag must refuse, from its type and choices."""
    kind = action.type
    if hasattr(kind, "low"):  # cli.number_type and cli.number_list
        values = _bad_numbers(kind.kind, kind.low, kind.strict, kind.high)
        if getattr(kind, "separator", None):
            values = [v for v in values if v] + [",", "1,x"]
        return values
    if hasattr(kind, "choices"):  # cli.choice_list
        return ["nope", "", ","]
    if action.choices is not None:
        return ["no-such-choice"]
    if kind not in (None, str, Path) and callable(kind):  # another custom type
        return ["", "x@y"]
    return []


def _with_base(script: str, flag: str, tail: list[str]) -> tuple[str, ...]:
    """The script's base arguments without ``flag``, then ``tail``."""
    base = [[f, *values] for f, values in BASE.get(script, {}).items() if f != flag]
    return tuple([word for group in base for word in group] + tail)


def _takes_values(action: argparse.Action) -> bool:
    return action.nargs not in (0, "?", "*")


def cases(script: str, parser: argparse.ArgumentParser) -> list[Case]:
    """Every generated bad command line of ``script`` (module doc)."""
    out = [Case(script, _with_base(script, "", ["--no-such-flag"]), "--no-such-flag", "parse"),
           Case(script, _with_base(script, "", ["stray"]), "stray", "parse")]
    for action in parser._actions:
        if isinstance(action, argparse._HelpAction) or not action.option_strings:
            continue
        flag = flag_name(action)
        if not _takes_values(action):
            out.append(Case(script, _with_base(script, flag, [f"{flag}=1"]), flag, "parse"))
            continue
        out.append(Case(script, _with_base(script, flag, [flag]), flag, "parse"))
        for value in _bad_values(action):
            out.append(Case(script, _with_base(script, flag, [flag, value]), flag, "parse"))
        rule = getattr(action, "output", None)
        if rule is not None:
            name = "out" if rule.directory else "out" + (rule.suffixes[0] if rule.suffixes
                                                           else ".json")
            bad = [f"{UNDER_A_FILE}/{name}", "{file}" if rule.directory else "{tmp}"]
            if rule.suffixes:
                bad.append("{tmp}/out.wrong")
            for path in bad:
                out.append(Case(script, _with_base(script, flag, [flag, path]), flag,
                                "output"))
        if getattr(action, "input", False):
            for path in ("{tmp}/missing.zip", "{empty}", "{text}", "{junk}", "{folder}",
                         "{nested}"):
                out.append(Case(script, _with_base(script, flag, [flag, path]), "", "run"))
    return out


def _parsers() -> dict[str, argparse.ArgumentParser | str]:
    """Each script's parser, or why there is none: text (a missing extra is no failure
    of the script, but a missing ``build_parser`` is)."""
    out = {}
    for script in SCRIPTS:
        try:
            module = load_script(script)
        except ImportError as exc:
            out[script] = f"skip: {script} does not import here: {exc}"
            continue
        builder = getattr(module, "build_parser", None)
        out[script] = builder() if callable(builder) else f"{script} has no build_parser()"
    return out


PARSERS = _parsers()
CASES = [c for s, p in PARSERS.items() if not isinstance(p, str) for c in cases(s, p)]
CASES += [Case(s, tuple(a), n, "run") for s, a, n in SEMANTIC]
# as processes: every case that passes the parser, and one flag error per flag (a parser
# error is the same in process; the process adds what the script prints on import)
_FIRST = {(c.script, c.names): c for c in reversed(CASES) if c.stage == "parse"}
PROCESS_CASES = [c for c in CASES if c.stage != "parse" or _FIRST[c.script, c.names] is c]


@pytest.fixture(scope="module")
def files(tmp_path_factory) -> dict[str, str]:
    """The placeholders of the cases: a scratch folder, a plain file, an empty file, a
    text file, a zip of junk, a folder and an (empty) evaluation report."""
    tmp = tmp_path_factory.mktemp("cli-cases")
    (tmp / "file").write_text("a plain file")
    (tmp / "empty.zip").write_bytes(b"")
    (tmp / "text.json").write_text("not json, not a model")
    with zipfile.ZipFile(tmp / "junk.zip", "w") as z:
        z.writestr("data", "{not json")
    (tmp / "folder.zip").mkdir()
    (tmp / "report.json").write_text(json.dumps({"settings": {"scenarios": ["single"],
                                                              "methods": ["ccc"]},
                                                 "episodes": []}))
    depth = 100_000  # past the JSON parser's recursion limit
    (tmp / "nested.json").write_text("[" * depth + "]" * depth)
    (tmp / "ccc_report.json").write_text(json.dumps(  # what baselines/ccc_policy.py writes
        {"scenario": "single", "seeds": [10000], "settings": {"scenario": "single"},
         "episodes": [{"seed": 10000, "metrics": {"hole_seconds": 16.0}}], "summary": {}}))
    model = ROOT / "agents/models/ppo_repair.zip"
    (tmp / "beside").mkdir()
    (tmp / "beside/model.zip").write_bytes(model.read_bytes())
    (tmp / "beside/model.json").write_text('{"train": ' + "[" * depth + "]" * depth + "}")
    with zipfile.ZipFile(model) as src, zipfile.ZipFile(tmp / "garbage.zip", "w") as z:
        for name in src.namelist():  # SB3's own data, garbage where the weights belong
            z.writestr(name, b"garbage weights" * 9 if name.endswith(".pth")
                       else src.read(name))
    return {"tmp": str(tmp), "file": str(tmp / "file"), "empty": str(tmp / "empty.zip"),
            "text": str(tmp / "text.json"), "junk": str(tmp / "junk.zip"),
            "folder": str(tmp / "folder.zip"), "report": str(tmp / "report.json"),
            "nested": str(tmp / "nested.json"), "ccc_report": str(tmp / "ccc_report.json"),
            "nested_model": str(tmp / "beside/model.zip"),
            "garbage": str(tmp / "garbage.zip")}


def resolve(argv, files) -> list[str]:
    """``argv`` with the placeholders of :func:`files` filled in (JSON texts kept)."""
    return [a if a.startswith(("{not", '{"', "[")) else a.format(**files) for a in argv]


def _one_error_line(err: str, case: Case, files) -> str:
    """The single ``error:`` line of ``err``, the last line, naming the case's word."""
    assert "Traceback" not in err, err[-2000:]
    lines = [line for line in err.splitlines() if line.strip()]
    errors = [line for line in lines if "error:" in line]
    assert len(errors) == 1 and lines[-1] == errors[0], err[-2000:]
    names = resolve([case.names], files)[0]
    assert names in errors[0], f"{errors[0]!r} does not name {names!r}"
    return errors[0]


def test_every_script_has_a_parser_builder_on_the_cli_parser():
    """Every script builds its parser in ``build_parser()`` with ``cli.ArgumentParser``
    (one error line, no usage block), so the cases above reach it."""
    assert [p for p in PARSERS.values() if isinstance(p, str) and not p.startswith("skip")] \
        == []
    assert {s: type(p).__name__ for s, p in PARSERS.items()
            if not isinstance(p, (ArgumentParser, str))} == {}
    skipped = [p for p in PARSERS.values() if isinstance(p, str)]
    if skipped:
        pytest.skip("; ".join(skipped))


@pytest.mark.parametrize("script", sorted(s for s, p in PARSERS.items()
                                          if not isinstance(p, str)))
def test_every_number_flag_has_a_range_and_every_file_flag_a_role(script):
    """A bare ``type=float`` lets nan and inf through; an output the script does not
    declare is not probed before the work (and no case is generated for it)."""
    unranged, undeclared = [], []
    for action in PARSERS[script]._actions:
        if action.type in (int, float) and action.choices is None:
            unranged.append(flag_name(action))
        looks_like_output = action.dest in ("output", "out", "json", "plot", "plots",
                                            "video", "report")
        if looks_like_output and not hasattr(action, "output"):
            undeclared.append(flag_name(action))
    assert (unranged, undeclared) == ([], [])


def test_the_cases_reach_every_flag_of_every_script():
    for script, parser in PARSERS.items():
        if isinstance(parser, str):
            continue
        flags = {flag_name(a) for a in parser._actions
                 if a.option_strings and not isinstance(a, argparse._HelpAction)}
        named = {c.names for c in CASES if c.script == script}
        assert flags <= named, f"{script}: no case for {sorted(flags - named)}"


@pytest.mark.parametrize("case", [c for c in CASES if c.stage == "parse"], ids=lambda c: c.id)
def test_a_bad_flag_is_one_error_line_and_status_2(case, files, capsys):
    parser = PARSERS[case.script]
    try:
        args = parser.parse_args(resolve(case.argv, files))
    except SystemExit as exc:
        assert exc.code == 2
    else:
        pytest.fail(f"accepted: {vars(args)}")
    captured = capsys.readouterr()
    assert captured.out == ""
    assert len(captured.err.splitlines()) == 1
    _one_error_line(captured.err, case, files)


class GotPastTheChecks(BaseException):
    """The script started its work: a bad output was not refused before it."""


@contextlib.contextmanager
def _deadline(seconds: int):
    def alarm(signum, frame):
        raise GotPastTheChecks(f"still running after {seconds} s")

    previous = signal.signal(signal.SIGALRM, alarm)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)


@pytest.mark.parametrize("case", [c for c in CASES if c.stage == "output"], ids=lambda c: c.id)
def test_a_bad_output_is_refused_before_the_work(case, files, capsys, monkeypatch, tmp_path):
    """Refused before the work, and before anything is written: neither in the working
    folder (where default outputs go) nor beside the case's files."""
    monkeypatch.chdir(tmp_path)
    monkeypatch.delenv("SWARM_ENV_DEBUG", raising=False)
    main = load_script(case.script).main
    before = sorted(Path(files["tmp"]).rglob("*"))
    with _deadline(120):
        try:
            status = run_cli(main, resolve(case.argv, files))
        except SystemExit as exc:
            status = exc.code
    assert status == 2
    _one_error_line(capsys.readouterr().err, case, files)
    assert list(tmp_path.iterdir()) == [] and sorted(Path(files["tmp"]).rglob("*")) == before


FOREIGN_INPUTS = [c for c in CASES if c.stage == "run" and c.names.endswith((".json", ".zip"))
                  and "{text}" not in c.argv]


@pytest.mark.parametrize("case", FOREIGN_INPUTS, ids=lambda c: c.id)
def test_a_foreign_or_damaged_input_file_is_one_error_line_naming_it(case, files, capsys,
                                                                     monkeypatch, tmp_path):
    """Issue 25, defects 11-13: another script's report, JSON nested past the parser and
    an SB3 zip with garbage weights each end in one line naming the file, status 2, and
    nothing written."""
    monkeypatch.chdir(tmp_path)
    monkeypatch.delenv("SWARM_ENV_DEBUG", raising=False)
    with _deadline(300):
        try:
            status = run_cli(load_script(case.script).main, resolve(case.argv, files))
        except SystemExit as exc:  # a flag's error through parser.error
            status = exc.code
    assert status == 2
    err = capsys.readouterr().err
    _one_error_line(err, case, files)
    assert list(tmp_path.iterdir()) == [] and not Path(files["tmp"], "run").exists()


def _run(script: str, argv: list[str], cwd: Path) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k != "SWARM_ENV_DEBUG"}
    return subprocess.run([sys.executable, str(ROOT / script), *argv], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=600)


@pytest.mark.slow
@pytest.mark.parametrize("case", PROCESS_CASES, ids=lambda c: c.id)
def test_the_cases_as_processes(case, files, tmp_path):
    """The process: exit status 2 and one error line, the last, never a traceback."""
    proc = _run(case.script, resolve(case.argv, files), tmp_path)
    assert proc.returncode == 2, proc.stderr[-2000:]
    line = _one_error_line(proc.stderr, case, files)
    if case.stage == "run" and not case.names:  # an input: the line names the flag or file
        flag, path = case.argv[-2], case.argv[-1]
        assert flag in line or Path(resolve([path], files)[0]).name in line, line


@pytest.mark.slow
@pytest.mark.parametrize("script", SCRIPTS)
def test_help_exits_0_and_describes_every_flag(script, tmp_path):
    proc = _run(script, ["--help"], tmp_path)
    assert proc.returncode == 0 and proc.stderr == ""
    parser = PARSERS[script]
    if not isinstance(parser, str):
        for action in parser._actions:
            assert flag_name(action) in proc.stdout or not action.option_strings


def test_number_cases_are_outside_their_range():
    """The generator's values for a range are refused by that range's own type."""
    from swarm_env.cli import number_type
    for kind, low, strict, high in ((int, 1, False, None), (float, 0.0, True, 1.0),
                                    (float, 0.0, False, None), (int, 0, False, 2**63 - 1)):
        parse = number_type(kind, low, strict, high)
        for text in _bad_numbers(kind, low, strict, high):
            with pytest.raises(argparse.ArgumentTypeError):
                parse(text)
        assert math.isfinite(parse(str(low + 1 if kind is int else low + 0.5)))

