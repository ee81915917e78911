"""`hoic` in a subprocess that a test can stop with Ctrl-C (SIGINT)."""

from __future__ import annotations

import sys

_START = (
    "import signal, sys; signal.signal(signal.SIGINT, signal.default_int_handler); "
    "from hoic.cli import main; sys.exit(main(sys.argv[1:]))"
)


def hoic_command(*args: str) -> list[str]:
    """The command line of ``hoic ARGS`` with SIGINT raising KeyboardInterrupt in it.

    A process that a non-interactive shell starts in the background inherits SIGINT ignored,
    and Python then leaves it ignored; a test run started that way could not stop the command
    with Ctrl-C.
    """
    return [sys.executable, "-c", _START, *args]
