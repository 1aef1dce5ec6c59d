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


# ---------------------------------------------------------------------------- errors and interrupts
def test_debug_shows_the_traceback_instead(capsys):
    from ompl_lqr.errors import ModelError

    with pytest.raises(ModelError, match="unknown robot"):
        cli.main(["demo", "--robot", "no_such_robot", "--debug"])


def test_a_bug_is_one_line_with_exit_3(monkeypatch, capsys):
    from ompl_lqr.commands import demo

    def broken(args):
        return 1 / 0

    monkeypatch.setattr(demo, "run", broken)
    assert cli.main(["demo"]) == cli.EXIT_INTERNAL
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and "internal error: ZeroDivisionError" in lines[0] and "--debug" in lines[0]


def test_an_os_error_names_the_file(monkeypatch, capsys):
    import errno

    from ompl_lqr.commands import demo

    def full(args):
        raise OSError(errno.ENOSPC, "No space left on device", "/data/out/report.md")

    monkeypatch.setattr(demo, "run", full)
    assert cli.main(["demo"]) == 2
    assert capsys.readouterr().err.strip() == "ompl-lqr demo: error: /data/out/report.md: No space left on device"


def test_argparse_errors_are_one_line(capsys):
    with pytest.raises(SystemExit) as exc:
        cli.main(["plan"])
    assert exc.value.code == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and "--scene" in lines[0] and "usage" not in lines[0]


def test_the_sigint_handler_is_restored(monkeypatch):
    import signal

    from ompl_lqr.commands import demo

    before = signal.getsignal(signal.SIGINT)
    monkeypatch.setattr(demo, "run", lambda args: 0)
    assert cli.main(["demo"]) == 0
    assert signal.getsignal(signal.SIGINT) is before


SLOW_COMMAND = """
import sys, time
from ompl_lqr import cli
from ompl_lqr.commands import demo

def slow(args):
    try:
        print("ready", flush=True)
        while True:
            time.sleep(0.02)
    except KeyboardInterrupt:
        print("cleaning up", flush=True)   # a slow clean-up, interrupted again when TWICE
        time.sleep(float(sys.argv[1]))
        raise

demo.run = slow
sys.exit(cli.main(["demo"]))
"""


@pytest.mark.parametrize("twice", [False, True])
def test_interrupts_give_one_line_and_exit_130(tmp_path, twice):
    """Ctrl-C: the command stops cleanly (exit 130, one line). Ctrl-C again during the clean-up:
    exit 130 at once, still one line, never a traceback from inside the handler."""
    import os
    import signal
    import subprocess
    import sys
    from pathlib import Path

    script = tmp_path / "slow.py"
    script.write_text(SLOW_COMMAND)
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[1])}
    proc = subprocess.Popen([sys.executable, str(script), "30" if twice else "0"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env)
    try:
        assert proc.stdout.readline().strip() == "ready"
        proc.send_signal(signal.SIGINT)
        assert proc.stdout.readline().strip() == "cleaning up"
        if twice:
            proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
    lines = err.strip().splitlines()
    assert proc.returncode == 130, err
    assert "Traceback" not in err and len(lines) == 1, err
    assert lines[0] == ("ompl-lqr demo: interrupted twice, stopping now" if twice else "ompl-lqr demo: interrupted")
