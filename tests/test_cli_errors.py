"""User errors come out as one line naming the flag or file and the value, exit code 2; --debug
shows the traceback (issue 19 #8)."""

from __future__ import annotations

import subprocess
import sys

import pytest

from connector_bc.cli import main


def _one_line(capsys) -> str:
    err = capsys.readouterr().err.strip()
    assert "Traceback" not in err
    lines = err.splitlines()
    assert len(lines) == 1, err
    return lines[0]


@pytest.mark.parametrize(("argv", "expected"), [
    (["collect", "--connector", "{tmp}/BAD.toml", "--grid", "1,1,1", "--out", "{tmp}/s.zarr"], "BAD.toml"),
    (["evaluate", "--policy", "{tmp}/no/such/run"], "no/such/run"),
    (["evaluate", "--policy", "blind", "--connector", "nope", "--trials", "1"], "nope"),
    (["train", "--data", "{tmp}", "--out", "{tmp}/run"], "not a zarr store"),
    (["train", "--data", "{tmp}", "--out", "{tmp}/run", "--epochs", "-1"], "--epochs -1"),
    (["train", "--data", "{tmp}", "--out", "{tmp}/run", "--trials", "-1"], "--trials -1"),
    (["collect", "--connector", "D", "--grid", "1,1,1", "--max-attempts", "0", "--out", "{tmp}/e.zarr"],
     "--max-attempts 0"),
    (["collect", "--connector", "D", "--grid", "1,1,1", "--image-size", "0", "--out", "{tmp}/e.zarr"],
     "--image-size 0"),
])
def test_user_error_is_one_line_with_exit_code_2(tmp_path, capsys, argv, expected):
    (tmp_path / "BAD.toml").write_text("name = 3\n")
    argv = [a.replace("{tmp}", str(tmp_path)) for a in argv]
    assert main(argv) == 2
    line = _one_line(capsys)
    assert line.startswith("connector-bc") and expected in line, line
    assert not (tmp_path / "e.zarr").exists()  # validated before anything was created


def test_debug_shows_the_traceback(tmp_path):
    done = subprocess.run([sys.executable, "-m", "connector_bc.cli", "train", "--data", str(tmp_path), "--out",
                           str(tmp_path / "run"), "--debug"], capture_output=True, text=True, timeout=120)
    assert done.returncode != 0 and "Traceback" in done.stderr


def test_ctrl_c_outside_the_batch_loop_is_one_line_and_exit_130(monkeypatch, capsys):
    """A KeyboardInterrupt anywhere in a command (not only in train's batch loop) ends it with one
    line and exit code 130, never a traceback."""
    import connector_bc.data.commands as data_commands

    def interrupted(argv, prog):
        raise KeyboardInterrupt

    monkeypatch.setattr(data_commands, "dataset", interrupted)
    assert main(["dataset", "info", "x"]) == 130
    assert "interrupted" in _one_line(capsys)


@pytest.mark.parametrize("exception", ["training", "improve", "finetune"])
def test_each_commands_saved_interruption_exits_130_with_its_resume_line(monkeypatch, capsys, exception):
    """train, improve and finetune-rl raise their own Interrupted after saving; cli.main alone
    prints its message (how to resume) and exits 130."""
    import connector_bc.data.commands as data_commands
    from connector_bc.finetune.train import FinetuneInterrupted
    from connector_bc.improve.loop import ImproveInterrupted
    from connector_bc.training.trainer import TrainingInterrupted

    kind = {"training": TrainingInterrupted, "improve": ImproveInterrupted, "finetune": FinetuneInterrupted}[exception]

    def interrupted(argv, prog):
        raise kind("interrupted in epoch 2; resume with: connector-bc train --resume")

    monkeypatch.setattr(data_commands, "dataset", interrupted)
    assert main(["dataset", "info", "x"]) == 130
    out = capsys.readouterr()
    assert "resume with: connector-bc train --resume" in out.out + out.err and "Traceback" not in out.out + out.err


def test_the_entry_point_turns_an_ignored_sigint_and_sigterm_into_an_interrupt():
    """A background job (`cmd &` in a script) starts with SIGINT ignored; `kill -INT` and `kill`
    must still stop it the way Ctrl-C does, saving what it has."""
    import subprocess
    import sys

    code = """
import os, signal
signal.signal(signal.SIGINT, signal.SIG_IGN)
from connector_bc import cli
cli._interrupt_on_signals()
for sig in (signal.SIGINT, signal.SIGTERM):
    try:
        os.kill(os.getpid(), sig)
        signal.pause() if hasattr(signal, "pause") else None
    except KeyboardInterrupt:
        print("interrupted", sig.name)
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.stdout.split("\n")[:2] == ["interrupted SIGINT", "interrupted SIGTERM"], out.stderr[-2000:]
