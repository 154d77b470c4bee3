"""A warm Fast Downward: run by path as a process of its own, it forks each translation and each search.

``FastDownward`` starts it once (``python downward_server.py SEARCH_BINARY`` with the bundled translator's
folder on PYTHONPATH) so a call pays neither the interpreter's start nor the translator's imports (together about
two thirds of the translator's time on the office problems), nor a fork of the vlinbt process (with
torch and PyBullet loaded, a fork that sets limits costs tens of milliseconds). It reads one JSON request
a line on stdin, ``{"folder": F, "limits": [cpu s, address space bytes, file size bytes], "search": OPTIONS}``,
and starts a child with the limits in ``F``: without ``search`` a fork of itself that runs the translator's
``main()`` on ``domain.pddl`` and ``problem.pddl``, its output in ``translate.log``, exiting with the
translator's own exit codes (``__main__`` of the translate package); with ``search`` (a list of options,
no shell) the search binary given at its start, on ``output.sas`` as stdin, its output in ``search.log``. The server answers
``pid <pid>`` at once (the caller kills that pid past its deadline) and then ``rc <exit code> <cpu s>``
(the exit code minus the signal number if a signal ended it; the child's user + system CPU time). Each translation runs in a fresh copy of the warm process, so
no state of one is seen by the next. Stdin's end (its parent gone) ends it.

No vlinbt imports: it must start fast and needs only the translator.
"""

import json
import os
import resource
import signal
import subprocess
import sys
import traceback

from fast_downward.translate import pddl_parser
from fast_downward.translate.main import main as translate_main
from fast_downward.translate.options import set_options

TRANSLATE_OUT_OF_MEMORY = 20
TRANSLATE_OUT_OF_TIME = 21
TRANSLATE_INPUT_ERROR = 31


def _limit(limits: list[int]) -> None:
    cpu, mem, fsize = limits
    resource.setrlimit(resource.RLIMIT_AS, (mem, mem))
    resource.setrlimit(resource.RLIMIT_FSIZE, (fsize, fsize))
    resource.setrlimit(resource.RLIMIT_CPU, (cpu, cpu + 1))
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _search(search_bin: str, folder: str, limits: list[int], options: list[str]) -> subprocess.Popen:
    """The search binary on ``folder/output.sas``, started with the limits (a child of this small process)."""
    with (
        open(os.path.join(folder, "search.log"), "wb") as log,
        open(os.path.join(folder, "output.sas"), "rb") as sas,
    ):
        return subprocess.Popen(
            [search_bin, *map(str, options)],
            cwd=folder,
            stdin=sas,
            stdout=log,
            stderr=subprocess.STDOUT,
            preexec_fn=lambda: _limit(limits),
        )


def _translate(folder: str, limits: list[int]) -> int:
    """In the forked child: the translator's ``__main__``, with limits and output redirected."""
    log = os.open(os.path.join(folder, "translate.log"), os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
    os.dup2(log, 1)
    os.dup2(log, 2)
    os.chdir(folder)
    _limit(limits)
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
    search_bin = sys.argv[1]
    for line in sys.stdin:
        request = json.loads(line)
        folder, limits, options = request["folder"], request["limits"], request.get("search")
        if options is not None:
            proc = _search(search_bin, folder, limits, options)
            pid = proc.pid
        else:
            pid = os.fork()
            if pid == 0:
                code = 1
                try:
                    code = _translate(folder, limits)
                finally:
                    sys.stdout.flush()
                    sys.stderr.flush()
                    os._exit(code)
        out.write(f"pid {pid}\n")
        out.flush()
        _, status, usage = os.wait4(pid, 0)
        if options is not None:
            proc.returncode = os.waitstatus_to_exitcode(status)  # reaped here, with its CPU time
        out.write(f"rc {os.waitstatus_to_exitcode(status)} {usage.ru_utime + usage.ru_stime:.6f}\n")
        out.flush()


if __name__ == "__main__":
    serve()
