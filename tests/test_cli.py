import pytest

from ompl_lqr import cli


def test_help_lists_every_command(capsys):
    with pytest.raises(SystemExit) as exc:
        cli.main(["--help"])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    for name, _, _ in cli.COMMANDS:
        assert name in out


@pytest.mark.parametrize("name", [c[0] for c in cli.COMMANDS])
def test_every_command_takes_seed_and_logging_flags(name, capsys):
    with pytest.raises(SystemExit):
        cli.main([name, "--help"])
    out = capsys.readouterr().out
    assert "--seed" in out and "--verbose" in out and "--quiet" in out


def test_demo_prints_model_summary_and_lqr(capsys):
    assert cli.main(["demo", "--seed", "3"]) == 0
    out = capsys.readouterr().out
    assert "16 states, 8 inputs" in out and "spectral radius" in out


def test_library_errors_become_one_line_messages(capsys):
    assert cli.main(["demo", "--robot", "no_such_robot"]) == 2
    err = capsys.readouterr().err
    assert "unknown robot" in err and "Traceback" not in err


def test_the_library_never_imports_the_commands():
    """Only cli.py (and the commands themselves) may import ompl_lqr.commands: the CLI sits on top."""
    import ast
    from pathlib import Path

    import ompl_lqr

    root = Path(ompl_lqr.__file__).parent
    offenders = []
    for path in root.rglob("*.py"):
        rel = path.relative_to(root)
        if rel.parts[0] == "commands" or rel == Path("cli.py"):
            continue
        package = ["ompl_lqr", *rel.parent.parts]
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom):       # resolve "from ..commands import x" etc.
                base = package[:len(package) - node.level + 1] if node.level else []
                module = ".".join(base + ([node.module] if node.module else []))
                names = [module] + [f"{module}.{a.name}" for a in node.names]
            elif isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            else:
                continue
            if any(n == "ompl_lqr.commands" or n.startswith("ompl_lqr.commands.") for n in names):
                offenders.append(str(rel))
    assert offenders == []
