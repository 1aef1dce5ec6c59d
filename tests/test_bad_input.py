"""The bad-input corpus (issue 10): several hundred malformed inputs, GENERATED from the shipped files
(every field of each scene, scenario, robot, URDF link and planner configuration, mutated into a
wrong type, a non-finite or out-of-range value, an unknown key), the command flags, the YAML and
trajectory file formats and unwritable output folders. Each case runs through the real entry point
``ompl_lqr.cli.main`` and must give exit code 2, exactly one line on stderr that names the field (or
the file), and no traceback. Every case fails while its inputs are read, before any planning."""
from __future__ import annotations

import copy
import math
import os
import pickle
import re
import subprocess
import sys
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np
import pytest
import yaml

from ompl_lqr import resources
from ompl_lqr.cli import main
from ompl_lqr.planning import ompl_params, parameters, registry
from ompl_lqr.trajectory import Trajectory

BOGUS = "bogus_key"
FREE_FORM = {("planner",), ("controller",), ("controller", "options")}   # mappings of any keys (not checked)


@dataclass(frozen=True)
class Case:
    id: str
    make: Callable[[Path], tuple[list[str], str]]   # tmp_path -> (argv, text the error line must contain)


# ---------------------------------------------------------------------------- generating mutations
def dotted(path: tuple) -> str:
    out = ""
    for p in path:
        out += f"[{p}]" if isinstance(p, int) else (f".{p}" if out else str(p))
    return out


def is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def mutations(doc, path: tuple = ()):
    """(path, mutation name, new value, expected field) for every field of ``doc``: the first item
    of a list of mappings stands for all of them (same schema)."""
    if isinstance(doc, dict):
        if path not in FREE_FORM:
            yield path + (BOGUS,), "unknown_key", 1, dotted(path + (BOGUS,))
        if path:
            yield path, "list_for_mapping", [1, 2], dotted(path)
        for key, value in doc.items():
            yield from mutations(value, path + (key,))
    elif isinstance(doc, list) and doc and all(is_number(v) for v in doc):
        yield path + (0,), "text_item", "abc", dotted(path)
        yield path + (0,), "nan_item", math.nan, dotted(path)
        if len(doc) == 3:
            yield path, "four_items", doc + [0.0], dotted(path)
        yield path, "mapping_for_list", {"a": 1}, dotted(path)
    elif isinstance(doc, list) and doc and isinstance(doc[0], dict):
        yield from mutations(doc[0], path + (0,))
    elif is_number(doc):
        for name, value in (("text", "abc"), ("nan", math.nan), ("inf", math.inf)):
            yield path, name, value, dotted(path)
    elif isinstance(doc, bool):
        yield path, "text_for_bool", "abc", dotted(path)
    elif isinstance(doc, str):
        yield path, "number_for_text", 123, dotted(path)


def mutated(doc, path: tuple, value):
    doc = copy.deepcopy(doc)
    target = doc
    for p in path[:-1]:
        target = target[p]
    if isinstance(target, list) and path[-1] == len(target):
        target.append(value)
    else:
        target[path[-1]] = value
    return doc


def load(path: Path):
    return yaml.safe_load(path.read_text())


def write_yaml(path: Path, doc) -> Path:
    path.write_text(yaml.safe_dump(doc, sort_keys=False, allow_unicode=True))
    return path


def out_flag(tmp: Path, command: list[str] | None = None) -> list[str]:
    """``--out`` in a fresh folder (demo writes nothing and has no --out)."""
    return [] if command and command[0] == "demo" else ["--out", str(tmp / "out")]


# ---------------------------------------------------------------------------- scenes, scenarios
SCENES = sorted(p for p in (resources.data_dir() / "scenes").glob("*.yaml") if "goal" in load(p))
SCENARIO = resources.scene_file("pyramid_assembly")
REPLAN_SCENARIO = resources.scene_file("pyramid_replan")      # adds events: and replanning:


def plan_scene(scene: Path) -> list[str]:
    return ["plan", "--scene", str(scene), "--time", "0.1"]


def assemble_scenario(scenario: Path) -> list[str]:
    return ["assemble", "--scenario", str(scenario), "--no-progress"]


def file_cases(kind: str, files, command) -> list[Case]:
    cases, seen = [], set()
    for source in files:
        doc = load(source)
        for path, name, value, field in mutations(doc):
            key = (dotted(tuple(p if isinstance(p, str) else 0 for p in path)), name)
            if key in seen:
                continue
            seen.add(key)

            def make(tmp, doc=doc, path=path, value=value, field=field, source=source):
                target = write_yaml(tmp / source.name, mutated(doc, path, value))
                return command(target) + out_flag(tmp), field

            cases.append(Case(f"{kind}:{source.stem}:{dotted(path)}:{name}", make))
    return cases


def root_not_a_mapping(kind: str, command, suffix=".yaml") -> Case:
    def make(tmp):
        target = tmp / f"bad{suffix}"
        target.write_text("- 1\n- 2\n")
        argv = command(target)
        return argv + out_flag(tmp, argv), str(target)
    return Case(f"{kind}:root_is_a_list", make)


# ---------------------------------------------------------------------------- robots and URDFs
ROBOTS = sorted((resources.data_dir() / "robots").glob("*.yaml"))


def robot_doc(source: Path) -> dict:
    doc = load(source)
    doc["urdf"] = str((source.parent / doc["urdf"]).resolve())
    return doc


def demo_robot(robot: Path) -> list[str]:
    return ["demo", "--robot", str(robot)]


def robot_cases() -> list[Case]:
    cases, seen = [], set()
    for source in ROBOTS:
        doc = robot_doc(source)
        extra = [(("collision_radius",), "negative", -3.0, "collision_radius"),
                 (("limits",), "limits_removed", None, "limits"),
                 (("urdf",), "missing_urdf", "no_such.urdf", "urdf")]
        extra += [(("limits", group), f"{bad}_limit", value, f"limits.{group}")
                  for group in doc["limits"] for bad, value in (("zero", 0.0), ("negative", -1.0), ("text", "abc"))]
        for path, name, value, field in list(mutations(doc)) + extra:
            key = (dotted(path), name)
            if key in seen:
                continue
            seen.add(key)

            def make(tmp, doc=doc, path=path, value=value, field=field, source=source):
                new = mutated(doc, path, value)
                if value is None:
                    del new[path[-1]]
                return demo_robot(write_yaml(tmp / source.name, new)), field

            cases.append(Case(f"robot:{source.stem}:{dotted(path)}:{name}", make))
    return cases


def urdf_cases() -> list[Case]:
    """Each URDF link with an <inertial>: a negative mass, a text mass, a negative moment, moments
    breaking the triangle inequality; a zero mass on links that are alone on their joint."""
    source = resources.data_dir() / "robots" / "astrobee_arm.urdf"
    text = source.read_text()
    links = re.findall(r'<link name="([^"]+)">\s*<inertial>', text)
    alone = ("base_link", "arm_proximal_link")   # the distal link's body also holds the end-effector mass
    edits = {
        "negative_mass": lambda block: re.sub(r'<mass value="[^"]+"/>', '<mass value="-1.0"/>', block),
        "text_mass": lambda block: re.sub(r'<mass value="[^"]+"/>', '<mass value="heavy"/>', block),
        "negative_moment": lambda block: re.sub(r'ixx="[^"]+"', 'ixx="-0.5"', block),
        "triangle": lambda block: re.sub(r'<inertia [^>]+/>', '<inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" '
                                                               'iyz="0" izz="1.0"/>', block),
        "zero_mass": lambda block: re.sub(r'<mass value="[^"]+"/>', '<mass value="0"/>', block),
    }
    cases = []
    for link in links:
        for name, edit in edits.items():
            if name == "zero_mass" and link not in alone:
                continue

            def make(tmp, link=link, edit=edit):
                start = text.index(f'<link name="{link}">')
                end = text.index("</link>", start)
                (tmp / "bad.urdf").write_text(text[:start] + edit(text[start:end]) + text[end:])
                doc = robot_doc(resources.robot_file("astrobee_arm"))
                doc["urdf"] = "bad.urdf"
                return demo_robot(write_yaml(tmp / "bad_robot.yaml", doc)), f"link '{link}'"

            cases.append(Case(f"urdf:{link}:{name}", make))
    return cases


# ---------------------------------------------------------------------------- planner configurations
PLANNERS = sorted(resources.planners_dir().glob("*.yaml"))


def plan_with(planner: Path) -> list[str]:
    return ["plan", "--scene", "printer_to_site", "--planner", str(planner), "--time", "0.1"]


def planner_value_mutations(cfg_planner: str, section: str, key: str):
    """(name, value) mutations that a parameter can never take."""
    yield "text", "abc"
    yield "nan", math.nan
    if cfg_planner == registry.OURS:
        p = parameters.BY_NAME[key]
        if p.kind in ("float", "int") and p.low is not None:
            yield "below_range", p.low - 1e6
        if p.kind in ("float", "int") and p.high is not None:
            yield "above_range", p.high + 1e6
        if p.kind in ("bool", "choice"):
            yield "number", 7
    else:
        row = ompl_params.DECLARATIONS[cfg_planner[3:]][key]
        if row.suggestion == "0,1":
            yield "number_for_bool", 1
        elif row.suggestion is not None:
            low, high, _ = ompl_params.parse_suggestion(row.suggestion)
            yield "below_range", low - 1.0
            yield "above_range", high * 10 + 1


def planner_cases() -> list[Case]:
    cases, seen = [], set()
    for source in PLANNERS:
        doc = load(source)
        stem = source.stem
        edits = [("planner", "unknown_class", "og.NoSuchPlanner", "planner"),
                 ("objective", "unknown_objective", "speed", "objective"),
                 ("name", "name_not_the_file", "other_name", "name"),
                 ("params", "list_for_params", [1, 2], "params"),
                 (BOGUS, "unknown_key", 1, BOGUS),
                 (("params", BOGUS), "unknown_param", 1, f"params.{BOGUS}")]
        if doc["planner"] != registry.OURS:
            edits.append(("space", "space_for_ompl_planner", {"dt": 0.1}, "space"))
        for section in ("params", "space"):
            for key in (doc.get(section) or {}):
                for name, value in planner_value_mutations(doc["planner"], section, key):
                    edits.append(((section, key), name, value, f"{section}.{key}"))
        for path, name, value, field in edits:
            path = path if isinstance(path, tuple) else (path,)
            key = (doc["planner"], dotted(path), name)
            if key in seen:
                continue
            seen.add(key)

            def make(tmp, doc=doc, path=path, value=value, field=field, stem=stem):
                new = copy.deepcopy(doc)
                target = new
                for p in path[:-1]:
                    target = target.setdefault(p, {})
                target[path[-1]] = value
                return plan_with(write_yaml(tmp / f"{stem}.yaml", new)) + out_flag(tmp), field

            cases.append(Case(f"planner:{stem}:{dotted(path)}:{name}", make))
    return cases


# ---------------------------------------------------------------------------- YAML file formats
BOMB = "a: &a [" + ", ".join(['"lol"'] * 9) + "]\n" + "".join(
    f"{n}: &{n} [" + ", ".join([f"*{p}"] * 9) + "]\n" for p, n in zip("abcdefgh", "bcdefghi"))
YAML_FORMATS = {
    "empty": b"",
    "invalid_syntax": b"name: [1, 2\nstart: {\n",
    "not_utf8": b"name: \xff\xfe\x00 broken\n",
    "alias_bomb": BOMB.encode(),
    "recursive_alias": b"a: &a [*a]\n",
    "duplicate_key": b"name: a\nstart: 1\nstart: 2\n",
    "tab_indent": b"name: a\nbounds:\n\tposition: 1\n",
    "oversize": b"# " + b"x" * (2**20 + 10) + b"\nname: a\n",
}


def yaml_format_cases() -> list[Case]:
    commands = {"scene": plan_scene, "scenario": assemble_scenario, "robot": demo_robot, "planner": plan_with}
    cases = []
    for kind, command in commands.items():
        for name, body in YAML_FORMATS.items():
            def make(tmp, body=body, command=command):
                target = tmp / "broken.yaml"
                target.write_bytes(body)
                argv = command(target)
                return argv + out_flag(tmp, argv), str(target)
            cases.append(Case(f"yaml:{kind}:{name}", make))

        def missing(tmp, command=command):
            target = tmp / "missing.yaml"
            argv = command(target)
            return argv + out_flag(tmp, argv), str(target)

        def directory(tmp, command=command):
            target = tmp / "folder.yaml"
            target.mkdir()
            argv = command(target)
            return argv + out_flag(tmp, argv), str(target)

        cases += [Case(f"yaml:{kind}:missing_file", missing), Case(f"yaml:{kind}:a_folder", directory),
                  root_not_a_mapping(f"yaml:{kind}", command)]
    return cases


# ---------------------------------------------------------------------------- trajectory files
def good_trajectory(duration: float = 5.0, meta=None) -> Trajectory:
    t = np.linspace(0.0, duration, 6)
    meta = {"kind": "retimed", "robot": "astrobee_arm", **(meta or {})}
    return Trajectory(t, np.zeros((6, 16)), np.zeros((6, 8)), meta)


def npz(path: Path, **arrays) -> None:
    with open(path, "wb") as fh:
        np.savez(fh, **arrays)


def _arrays(**override):
    base = dict(t=np.arange(3.0), x=np.zeros((3, 16)), u=np.zeros((3, 8)), meta=np.array('{"kind": "retimed"}'))
    base.update(override)
    return {k: v for k, v in base.items() if v is not None}


TRAJECTORY_FILES = {
    "empty": lambda p: p.write_bytes(b""),
    "text": lambda p: p.write_text("t,x\n0,1\n"),
    "random_bytes": lambda p: p.write_bytes(np.random.default_rng(0).bytes(4096)),
    "pickle": lambda p: p.write_bytes(pickle.dumps({"t": [0, 1]})),
    "npy_array": lambda p: p.write_bytes(_npy_bytes()),
    "truncated": lambda p: p.write_bytes(_good_bytes(p)[:300]),
    "empty_zip": lambda p: zipfile.ZipFile(p, "w").close(),
    "text_times": lambda p: npz(p, **_arrays(t=np.array(["a", "b", "c"]))),
    "object_states": lambda p: npz(p, **_arrays(x=np.zeros((3, 16), dtype=object))),
    "no_inputs": lambda p: npz(p, **_arrays(u=None)),
    "meta_not_json": lambda p: npz(p, **_arrays(meta=np.array("{kind: retimed"))),
    "meta_a_list": lambda p: npz(p, **_arrays(meta=np.array("[1, 2]"))),
    "rows_mismatch": lambda p: npz(p, **_arrays(x=np.zeros((4, 16)))),
    "times_decreasing": lambda p: npz(p, **_arrays(t=np.array([0.0, 2.0, 1.0]))),
    "times_nan": lambda p: npz(p, **_arrays(t=np.array([0.0, np.nan, 2.0]))),
    "states_inf": lambda p: npz(p, **_arrays(x=np.full((3, 16), np.inf))),
    "no_samples": lambda p: npz(p, **_arrays(t=np.zeros(0), x=np.zeros((0, 16)), u=np.zeros((0, 8)))),
    "untimed_path": lambda p: Trajectory(np.arange(3.0), np.zeros((3, 16)), np.zeros((3, 8)),
                                         {"kind": "smoothed", "timing": "none (waypoint index)"}).save(p),
    "approximate": lambda p: good_trajectory(meta={"approximate": True, "goal_distance_m": 1.06}).save(p),
    "ten_million_seconds": lambda p: good_trajectory(1e7).save(p),
}


def _npy_bytes() -> bytes:
    import io

    buf = io.BytesIO()
    np.save(buf, np.zeros(3))
    return buf.getvalue()


def _good_bytes(tmp: Path) -> bytes:
    good = good_trajectory().save(tmp.parent / "good.npz")
    return good.read_bytes()


def trajectory_cases() -> list[Case]:
    cases = []
    for name, write in TRAJECTORY_FILES.items():
        def make(tmp, write=write):
            target = tmp / "reference.npz"
            write(target)
            return ["track", "--trajectory", str(target)] + out_flag(tmp), "trajectory"
        cases.append(Case(f"trajectory:{name}", make))
    return cases


# ---------------------------------------------------------------------------- command flags
NAME_FLAGS = ("robot", "scene", "scenario", "planner", "planners", "scenes", "controller")


def flag_cases() -> list[Case]:
    def with_reference(args):
        def argv(tmp):
            ref = good_trajectory().save(tmp / "ref.npz")
            return ["track", "--trajectory", str(ref)] + args
        return argv

    plan = lambda args: lambda tmp: ["plan", "--scene", "printer_to_site"] + args   # noqa: E731
    table = {
        "plan": (plan, {"--time": ["nan", "inf", "-inf", "0", "-1", "abc", "1e400"],
                        "--seed": ["-1", str(2**70), str(2**32), "1.5", "abc"],
                        "--smoother": ["bspline"], "--planner": ["no_such_planner"], "--scene": ["no_such_scene"]}),
        "track": (with_reference, {"--dt": ["0", "-0.1", "nan", "inf", "abc"], "--settle": ["-1", "nan", "inf"],
                                   "--substeps": ["0", "-3", "2.5"], "--horizon": ["0", "-1", "abc"],
                                   "--noise": ["-1", "nan", "inf"], "--payload": ["-1", "nan", "inf"],
                                   "--joints": ["a,b", "1", "nan,0"], "--disturbance": ["1,2", "x,y,z", "inf,0,0"],
                                   "--robot": ["no_such_robot"], "--scene": ["no_such_scene"]}),
        "assemble": (lambda args: lambda tmp: ["assemble", "--no-progress"] + args,
                     {"--parts": ["0", "-1", "99", "abc"], "--time-per-leg": ["0", "nan", "-1"],
                      "--planner": ["no_such_planner"], "--controller": ["no_such_controller"],
                      "--scenario": ["no_such_scenario"]}),
        "bench": (lambda args: lambda tmp: ["bench"] + args,
                  {"--time": ["0", "nan"], "--runs": ["0", "-2"], "--planners": ["no_such_planner"],
                   "--scenes": ["no_such_scene"], "--smoother": ["magic"]}),
        "bench-mpc": (lambda args: lambda tmp: ["bench-mpc"] + args,
                      {"--steps": ["0", "-5", "abc"], "--controllers": ["pid", ","], "--robot": ["no_such_robot"]}),
        "demo": (lambda args: lambda tmp: ["demo"] + args, {"--dt": ["0", "nan", "-1"], "--robot": ["no_such_robot"]}),
    }
    cases = []
    for command, (argv_for, flags) in table.items():
        for flag, values in flags.items():
            for value in values:
                def make(tmp, argv_for=argv_for, flag=flag, value=value, command=command):
                    out = [] if command == "demo" else out_flag(tmp)
                    named = flag.lstrip("-") in NAME_FLAGS   # an unknown name: the message quotes it
                    return argv_for([flag, value])(tmp) + out, value if named else flag
                cases.append(Case(f"flag:{command}:{flag}={value}", make))
        def unknown(tmp, argv_for=argv_for):
            return argv_for(["--no-such-flag"])(tmp), "--no-such-flag"
        cases.append(Case(f"flag:{command}:unknown_flag", unknown))
    return cases


# ---------------------------------------------------------------------------- output folders
def unwritable_dir() -> Path | None:
    """A folder this process cannot write in, or None (root writes through permission bits)."""
    for candidate in (Path("/sys"), Path("/proc")):
        try:
            probe = candidate / ".ompl-lqr-probe"
            probe.write_text("x")
            probe.unlink()
        except OSError:
            return candidate
    return None


def output_cases() -> list[Case]:
    commands = {
        "plan": lambda tmp: ["plan", "--scene", "printer_to_site"],
        "track": lambda tmp: ["track", "--trajectory", str(good_trajectory().save(tmp / "ref.npz"))],
        "assemble": lambda tmp: ["assemble", "--no-progress", "--parts", "1"],
        "bench": lambda tmp: ["bench", "--runs", "1", "--time", "0.1"],
        "bench-mpc": lambda tmp: ["bench-mpc", "--steps", "1"],
    }
    cases = []
    for command, argv in commands.items():
        def existing_file(tmp, argv=argv):
            (tmp / "taken").write_text("a file")
            return argv(tmp) + ["--out", str(tmp / "taken")], "--out"

        def under_a_file(tmp, argv=argv):
            (tmp / "taken").write_text("a file")
            return argv(tmp) + ["--out", str(tmp / "taken" / "sub")], "--out"

        def unwritable(tmp, argv=argv):
            folder = unwritable_dir()
            if folder is None:
                pytest.skip("every candidate folder is writable by this user")
            return argv(tmp) + ["--out", str(folder / "ompl-lqr-out")], "--out"

        cases += [Case(f"out:{command}:existing_file", existing_file),
                  Case(f"out:{command}:under_a_file", under_a_file),
                  Case(f"out:{command}:unwritable", unwritable)]
    return cases


# ---------------------------------------------------------------------------- the corpus
CORPUS = (file_cases("scene", SCENES, plan_scene) + file_cases("scenario", [SCENARIO, REPLAN_SCENARIO], assemble_scenario)
          + robot_cases() + urdf_cases() + planner_cases() + yaml_format_cases() + trajectory_cases()
          + flag_cases() + output_cases())


def test_the_corpus_is_large_and_generated():
    assert len(CORPUS) >= 150
    assert len({c.id for c in CORPUS}) == len(CORPUS)
    kinds = {c.id.split(":")[0] for c in CORPUS}
    assert kinds == {"scene", "scenario", "robot", "urdf", "planner", "yaml", "trajectory", "flag", "out"}


def run_cli(argv: list[str], capsys) -> tuple[int, list[str], str]:
    try:
        rc = main(argv)
    except SystemExit as exc:   # argparse
        rc = exc.code
    err = capsys.readouterr().err
    return rc, err.strip().splitlines(), err


@pytest.mark.parametrize("case", CORPUS, ids=[c.id for c in CORPUS])
def test_bad_input_is_one_line_exit_2(case, tmp_path, capsys):
    argv, expect = case.make(tmp_path)
    rc, lines, err = run_cli(argv, capsys)
    assert rc == 2, err
    assert len(lines) == 1, err
    assert "Traceback" not in err
    assert expect in lines[0], lines[0]
    assert lines[0].startswith("ompl-lqr")


SUBPROCESS_CASES = ["flag:plan:--seed=-1", "yaml:scene:alias_bomb", "robot:astrobee_arm:limits:limits_removed"]


@pytest.mark.parametrize("case_id", SUBPROCESS_CASES)
def test_bad_input_through_a_real_process(case_id, tmp_path):
    """The same contract seen from outside: the process's exit status, its whole stderr."""
    case = next(c for c in CORPUS if c.id == case_id)
    argv, expect = case.make(tmp_path)
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[1])}
    proc = subprocess.run([sys.executable, "-m", "ompl_lqr.cli", *argv], capture_output=True, text=True,
                          env=env, timeout=120)
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 2, proc.stderr
    assert len(lines) == 1 and expect in lines[0] and "Traceback" not in proc.stderr, proc.stderr
