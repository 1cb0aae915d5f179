"""The ``connector-bc`` command line.

Each subcommand is a function in a small module, imported only when that subcommand runs, so
``connector-bc --help`` stays fast and never imports torch or MuJoCo. Arguments are parsed by
``tyro`` from the function's signature and docstring.
"""

from __future__ import annotations

import importlib
import os
import select
import signal
import sys
import threading

from connector_bc.interrupted import Interrupted, take_sigint_as_ctrl_c

DEBUG_ENV = "CONNECTOR_BC_DEBUG"

# name -> (module, function, one-line help). A group (dataset, robot, study) is itself a function
# that dispatches its own subcommands.
COMMANDS: dict[str, tuple[str, str, str]] = {
    "connectors": ("connector_bc.connectors.commands", "list_connectors", "List the connector specs."),
    "evaluate": ("connector_bc.evaluation.commands", "evaluate", "Roll a policy out in the twin and report success."),
    "quickstart": ("connector_bc.quickstart", "quickstart", "The main job on the embedded default."),
    "collect": ("connector_bc.demos.commands", "collect", "Record demonstrations into a zarr store."),
    "dataset": ("connector_bc.data.commands", "dataset", "Inspect, validate, export or import a dataset (info | validate | export | import)."),
    "view": ("connector_bc.viz.commands", "view", "Log an episode of a store or run log to Rerun (or an .rrd file)."),
    "model-info": ("connector_bc.policy.commands", "model_info", "Parameter counts, feature sizes and FLOPs of a policy."),
    "export-onnx": ("connector_bc.policy.commands", "export_onnx", "Export a trained run to ONNX."),
    "train": ("connector_bc.train_commands", "train", "Train a BC policy on a dataset."),
    "improve": ("connector_bc.improve.commands", "improve", "Correct a policy with the operator's take-overs (HG-DAgger)."),
    "finetune-rl": ("connector_bc.finetune.commands", "finetune_rl", "Train a residual on a BC run with PPO in the twin (residual RL)."),
    "tune-baseline": ("connector_bc.evaluation.commands", "tune_baseline", "Tune a rule-based search on validation poses."),
    "study": ("connector_bc.experiments.commands", "study", "Run a study of the paper (or `study report DIR`)."),
    "robot": ("connector_bc.robot_commands", "robot", "Real UR robot: `robot run`, `robot record` or `robot improve`."),
}


def _usage() -> str:
    width = max(len(name) for name in COMMANDS)
    lines = ["usage: connector-bc COMMAND [ARGS...]", "", "commands:"]
    lines += [f"  {name:<{width}}  {help_}" for name, (_, _, help_) in COMMANDS.items()]
    lines += ["", "Run `connector-bc COMMAND --help` for the arguments of one command.",
              f"--debug (or {DEBUG_ENV}=1) shows the traceback of an error instead of one line."]
    return "\n".join(lines)


def _user_errors() -> tuple[type[BaseException], ...]:
    """What a user's input can cause: a bad value, path, spec, store, checkpoint or resume. Each
    message already names the file, the field and the value; a traceback would only hide it.
    SpecError, CheckpointError and ResumeMismatch are ValueErrors; StoreError is not."""
    from connector_bc.data.store import StoreError

    return (ValueError, FileNotFoundError, FileExistsError, NotADirectoryError, StoreError)


def _interrupt_on_signals() -> None:
    """A job started with ``&`` from a script ignores SIGINT (POSIX), and SIGTERM ends Python
    without its cleanup. Both become ``KeyboardInterrupt`` here, so that ``kill -INT`` or ``kill`` of
    a background train, collect or finetune-rl saves what it has, as Ctrl-C does."""

    def terminate(signum, frame):
        raise KeyboardInterrupt(signal.Signals(signum).name)

    take_sigint_as_ctrl_c()
    if signal.getsignal(signal.SIGTERM) is signal.SIG_DFL:
        signal.signal(signal.SIGTERM, terminate)


SIGPIPE_EXIT = 141
"""The exit code of a command whose reader closed the pipe early (``| head``): 128 + SIGPIPE (13),
what a shell reports for a tool that SIGPIPE ended."""


def main(argv: list[str] | None = None) -> int:
    try:
        code = _main(argv)
        sys.stdout.flush()  # here, not at exit: a reader that left early must fail inside the try
        return code
    except BrokenPipeError:
        if not _stdout_reader_gone():
            raise  # another pipe (a worker's): a real error
        # `connector-bc --help | head`: the reader has what it wanted, which is no error of ours.
        # Python's docs ("Note on SIGPIPE"): point stdout at devnull, so that the interpreter's own
        # flush at exit does not raise again, and end quietly.
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return SIGPIPE_EXIT


def _stdout_reader_gone() -> bool:
    """Whether stdout is a pipe whose reader has closed it (poll reports an error on its write end);
    True where that cannot be told, as Python's docs assume."""
    try:
        poller = select.poll()
        poller.register(sys.stdout.fileno(), select.POLLOUT)
        return any(events & (select.POLLERR | select.POLLHUP) for _, events in poller.poll(0))
    except (AttributeError, OSError, ValueError):  # no poll (Windows), no file descriptor
        return True


def _main(argv: list[str] | None) -> int:
    if argv is None and threading.current_thread() is threading.main_thread():
        _interrupt_on_signals()  # the console entry point only: never inside a caller's process
    argv = list(sys.argv[1:] if argv is None else argv)
    debug = os.environ.get(DEBUG_ENV) == "1" or "--debug" in argv
    argv = [a for a in argv if a != "--debug"]
    if not argv or argv[0] in ("-h", "--help"):
        print(_usage())
        return 0
    name, rest = argv[0], argv[1:]
    if name not in COMMANDS:
        print(f"connector-bc: unknown command {name!r}; known: {', '.join(COMMANDS)}", file=sys.stderr)
        return 2
    module_name, func_name, _ = COMMANDS[name]
    func = getattr(importlib.import_module(module_name), func_name)
    try:
        from connector_bc.sim.realism import fold_factor_flags

        rest = fold_factor_flags(rest)  # --realism.FACTOR on|off -> one --realism SPEC
        result = func(rest, prog=f"connector-bc {name}")
    except Interrupted as stop:  # saved; the message says how to resume
        if debug:
            raise
        from connector_bc.console import console

        console().print(f"[yellow]{stop}[/yellow]")
        return 130
    except KeyboardInterrupt:
        if debug:
            raise
        print(f"connector-bc {name}: interrupted (what was written so far is kept; most commands take --resume)",
              file=sys.stderr)
        return 130
    except _user_errors() as exc:
        if debug:
            raise
        message = " ".join(str(exc).split()) or type(exc).__name__
        print(f"connector-bc: error: {message}", file=sys.stderr)
        return 2
    return int(result or 0)


if __name__ == "__main__":
    raise SystemExit(main())
