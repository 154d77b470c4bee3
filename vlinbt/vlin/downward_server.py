"""A warm Fast Downward: run by path as a process of its own, it forks each translation and each search.

``FastDownward`` starts it once (``python downward_server.py`` with the bundled translator's folder on
PYTHONPATH) so a call pays neither the interpreter's start nor the translator's imports (together about
two thirds of the translator's time on the office problems), nor a fork of the vlinbt process (with
torch and PyBullet loaded, a fork that sets limits costs tens of milliseconds). It reads one JSON request
a line on stdin, ``{"folder": F, "limits": [cpu s, address space bytes, file size bytes], "exec": ARGV}``,
and forks a child that applies the limits in ``F``: without ``exec`` the child runs the translator's
``main()`` on ``domain.pddl`` and ``problem.pddl``, its output in ``translate.log``, exiting with the
translator's own exit codes (``__main__`` of the translate package); with ``exec`` (the search binary and
its options) it executes it on ``output.sas`` as stdin, its output in ``search.log``. The server answers
``pid <pid>`` at once (the caller kills that pid past its deadline) and then ``rc <exit code>`` (minus
the signal number if a signal ended it). Each translation runs in a fresh copy of the warm process, so
no state of one is seen by the next. Stdin's end (its parent gone) ends it.

No vlinbt imports: it must start fast and needs only the translator.
"""

import json
import os
import resource
import signal
import sys
import traceback

from fast_downward.translate import pddl_parser
from fast_downward.translate.main import main as translate_main
from fast_downward.translate.options import set_options

TRANSLATE_OUT_OF_MEMORY = 20
TRANSLATE_OUT_OF_TIME = 21
TRANSLATE_INPUT_ERROR = 31


def _child(folder: str, limits: list[int], log_name: str, stdin_name: str | None = None) -> None:
    """In the forked child: output to ``log_name``, stdin from ``stdin_name``, in ``folder``, limited."""
    log = os.open(os.path.join(folder, log_name), os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
    os.dup2(log, 1)
    os.dup2(log, 2)
    os.dup2(os.open(os.path.join(folder, stdin_name) if stdin_name else os.devnull, os.O_RDONLY), 0)
    os.chdir(folder)
    cpu, mem, fsize = limits
    resource.setrlimit(resource.RLIMIT_AS, (mem, mem))
    resource.setrlimit(resource.RLIMIT_FSIZE, (fsize, fsize))
    resource.setrlimit(resource.RLIMIT_CPU, (cpu, cpu + 1))
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _translate(folder: str, limits: list[int]) -> int:
    """In the forked child: the translator's ``__main__``, with limits and output redirected."""
    _child(folder, limits, "translate.log")
    signal.signal(signal.SIGXCPU, lambda *_: os._exit(TRANSLATE_OUT_OF_TIME))
    emergency_memory = None
    try:
        emergency_memory = b"x" * 10**7  # as the translator's __main__: room to report running out
        set_options(["domain.pddl", "problem.pddl"])
        translate_main()
        return 0
    except MemoryError:
        del emergency_memory  # frees the reserve (bound to None before the try)
        try:
            print("\nTranslator ran out of memory, traceback:")
            traceback.print_exc(file=sys.stdout)
        except MemoryError:
            pass
        return TRANSLATE_OUT_OF_MEMORY
    except pddl_parser.ParseError as exc:
        print(exc)
        return TRANSLATE_INPUT_ERROR
    except SystemExit as exc:  # the translator's sys.exit(...) on a bad input
        if isinstance(exc.code, int):
            return exc.code
        print(exc.code)
        return 1
    except BaseException:
        traceback.print_exc(file=sys.stdout)
        return 1


def serve() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the caller stops the children it wants stopped
    out = sys.stdout
    out.write("ready\n")
    out.flush()
    for line in sys.stdin:
        request = json.loads(line)
        folder, limits, argv = request["folder"], request["limits"], request.get("exec")
        pid = os.fork()
        if pid == 0:
            code = 1
            try:
                if argv:
                    _child(folder, limits, "search.log", "output.sas")
                    os.execv(argv[0], argv)
                code = _translate(folder, limits)
            finally:
                sys.stdout.flush()
                sys.stderr.flush()
                os._exit(code)
        out.write(f"pid {pid}\n")
        out.flush()
        _, status = os.waitpid(pid, 0)
        code = os.waitstatus_to_exitcode(status)
        out.write(f"rc {code}\n")
        out.flush()


if __name__ == "__main__":
    serve()
