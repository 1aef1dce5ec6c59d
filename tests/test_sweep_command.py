"""ompl-lqr sweep: the flags, --dry-run, and a bad-spec corpus generated from the shipped specs
(every field mutated as the bad-input corpus mutates scene files), each refused with exit 2 and one
line naming the spec field."""
import copy

import pytest
import yaml

from ompl_lqr import cli, resources
from test_bad_input import dotted, mutated, mutations

PLANNABLE = ("two_part_seeds", "two_part_monte_carlo", "two_part_controllers")


def _small(name: str) -> dict:
    """A shipped spec with at most 2 draws and 1 repeat, so each case validates in milliseconds."""
    doc = yaml.safe_load((resources.data_dir() / "sweeps" / f"{name}.yaml").read_text())
    doc["repeat"] = 1
    if "sample" in doc:
        doc["sample"]["count"] = 2
    return doc


def _cases():
    cases = []
    for name in PLANNABLE:
        doc = _small(name)
        for path, kind, value, field in mutations(doc):
            cases.append(pytest.param(name, path, value, field, id=f"{name}:{dotted(path)}:{kind}"))
    return cases


CASES = _cases()


def test_the_corpus_covers_every_field_of_the_shipped_specs():
    assert len(CASES) >= 40
    fields = {c.values[3] for c in CASES}
    assert {"seed", "repeat", "set.parts", "set.planner.time_per_leg", "sample.count",
            "sample.factors.payload_mass.uniform", "timeout_s"} <= fields


@pytest.mark.parametrize("name, path, value, field", CASES)
def test_a_bad_spec_is_one_line_naming_the_field(name, path, value, field, tmp_path, capsys):
    spec = tmp_path / "spec.yaml"
    spec.write_text(yaml.safe_dump(mutated(_small(name), path, value), sort_keys=False))
    rc = cli.main(["sweep", str(spec), "--dry-run"])
    lines = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(lines) == 1 and "Traceback" not in lines[0], lines
    assert f"error: {field}" in lines[0], lines[0]


@pytest.mark.parametrize("name", PLANNABLE)
def test_the_shipped_specs_dry_run(name, capsys):
    assert cli.main(["sweep", name, "--dry-run"]) == 0
    assert f"sweep {name}:" in capsys.readouterr().out


@pytest.mark.parametrize("argv, words", [(["--workers", "0"], "--workers"), (["--workers", "x"], "--workers"),
                                         (["--serial", "--address", "auto"], "not allowed with")])
def test_bad_flags_are_one_line(argv, words, capsys):
    with pytest.raises(SystemExit) as exc:
        cli.main(["sweep", "two_part_seeds", *argv])
    err = capsys.readouterr().err.strip().splitlines()
    assert exc.value.code == 2 and len(err) == 1 and words in err[0]


def test_an_out_that_is_a_file_is_refused_before_any_run(tmp_path, capsys):
    (tmp_path / "file").write_text("x")
    assert cli.main(["sweep", "two_part_seeds", "--out", str(tmp_path / "file")]) == 2
    err = capsys.readouterr().err.strip()
    assert "--out" in err and "existing file" in err
