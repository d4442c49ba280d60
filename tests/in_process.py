"""``acn …`` run in the test's own process: the same parser and ``run`` as ``python -m acn_mw``
(``acn_mw.commands.main``), its exit code, stdout and stderr, without a fresh interpreter's
~1 CPU s of start-up and imports. Each command keeps at least one test that starts the real
process (``--help``, exit codes); this is for the others."""

import contextlib
import io
import os
import subprocess

from acn_mw.commands import main


def acn_in_process(*args: str, cwd=None) -> subprocess.CompletedProcess:
    """``acn ARGS`` as :func:`subprocess.run` with ``capture_output=True, text=True`` reports it;
    argparse's own exits (bad options, exit 2) are returned, not raised."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.chdir(cwd or os.getcwd()), contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main([str(a) for a in args])
        except SystemExit as exc:  # as the interpreter exits: an int, None (0) or a message (1)
            code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
            if isinstance(exc.code, str):
                err.write(exc.code + "\n")
    return subprocess.CompletedProcess(["acn", *map(str, args)], code, out.getvalue(), err.getvalue())
