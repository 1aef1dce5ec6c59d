"""The YAML reader bounds the work of a hostile file and reports problems on one line."""
from __future__ import annotations

import pytest
import yaml

from ompl_lqr import resources, yamlfile
from ompl_lqr.errors import InputError, SceneError


def write(tmp_path, text: str | bytes, name: str = "doc.yaml"):
    path = tmp_path / name
    path.write_bytes(text if isinstance(text, bytes) else text.encode())
    return path


def test_shipped_files_read_as_pyyaml_reads_them():
    files = [*(resources.data_dir() / "scenes").glob("*.yaml"), *(resources.data_dir() / "robots").glob("*.yaml"),
             *resources.planners_dir().glob("*.yaml")]
    assert files
    for path in files:
        assert yamlfile.load_yaml(path, "file", "test") == yaml.safe_load(path.read_text()), path


def test_billion_laughs_is_refused_without_expanding(tmp_path):
    levels = "a: &a [" + ", ".join(['"lol"'] * 9) + "]\n" + "".join(
        f"{n}: &{n} [" + ", ".join([f"*{p}"] * 9) + "]\n" for p, n in zip("abcdefgh", "bcdefghi"))
    with pytest.raises(InputError, match="more than 100000 YAML nodes") as err:
        yamlfile.read_mapping(write(tmp_path, levels), "scene", "scene")
    assert len(str(err.value)) < 300


def test_small_aliases_and_merge_keys_still_work(tmp_path):
    doc = yamlfile.read_mapping(write(tmp_path, "base: &b {x: 1, y: 2}\nother:\n  <<: *b\n  y: 3\nlist: [*b, *b]\n"),
                                "f", "test")
    assert doc == {"base": {"x": 1, "y": 2}, "other": {"x": 1, "y": 3}, "list": [{"x": 1, "y": 2}] * 2}


def test_expanded_size_counts_aliases(tmp_path, monkeypatch):
    monkeypatch.setattr(yamlfile, "MAX_NODES", 50)
    small = "a: &a [1, 2, 3, 4, 5, 6, 7, 8, 9]\nb: [*a, *a]\n"                    # ~33 nodes expanded
    yamlfile.load_yaml(write(tmp_path, small), "f", "test")
    with pytest.raises(InputError, match="more than 50 YAML nodes"):
        yamlfile.load_yaml(write(tmp_path, small + "c: [*a, *a]\n"), "f", "test")   # ~55 expanded, 37 written


@pytest.mark.parametrize("text,message", [
    ("name: a\nstart: 1\nstart: 2\n", "duplicate key 'start' at line 3 (first at line 2)"),
    ("a:\n  b: 1\n  c: 2\n  b: 3\n", "duplicate key 'b' at line 4 (first at line 2)"),
    ("a: &a [*a]\n", "recursive alias at line 1"),
    ("a: [1, 2\n", "not valid YAML (did not find expected ',' or ']' at line 2"),
    ("- 1\n- 2\n", "must be a YAML mapping (got list)"),
    ("", "must be a YAML mapping (got NoneType)"),
])
def test_malformed_documents(tmp_path, text, message):
    with pytest.raises(SceneError) as err:
        yamlfile.read_mapping(write(tmp_path, text), "scene file", "scene", SceneError)
    assert message in str(err.value) and err.value.field == "scene file"
    assert "\n" not in str(err.value)


def test_size_encoding_and_reading_errors(tmp_path, monkeypatch):
    monkeypatch.setattr(yamlfile, "MAX_BYTES", 100)
    with pytest.raises(InputError, match="more than the 100 allowed"):
        yamlfile.load_yaml(write(tmp_path, "a: " + "x" * 200), "f", "scene")
    with pytest.raises(InputError, match="not UTF-8 text"):
        yamlfile.load_yaml(write(tmp_path, b"a: \xff\xfe"), "f", "scene")
    with pytest.raises(InputError, match="cannot read scene"):
        yamlfile.load_yaml(tmp_path / "missing.yaml", "f", "scene")
    with pytest.raises(InputError, match="Is a directory"):
        yamlfile.load_yaml(tmp_path, "f", "scene")
