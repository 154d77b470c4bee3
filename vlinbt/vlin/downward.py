"""Fast Downward (from ``up-fast-downward``) in processes of its own, with time, memory and output limits.

The driver script ``fast-downward.py`` costs about 50 ms of extra Python start-up per call, so by
default the two components are run directly, the way the driver runs them: the bundled translator
(``fast_downward.translate`` with ``builds/release/bin`` on PYTHONPATH) and then the search binary
reading ``output.sas`` on stdin, in a fresh temporary directory, with an argument list (no shell).
The translator and the search run from a warm server (``translator="warm"``, the default:
``downward_server.py``, started once per vlinbt process, forks a fresh copy of itself per translation and
per search) instead of a new Python process per translation and a fork of the vlinbt process per
search (``translator="process"``), which paid the interpreter's start and the translator's imports
each time, and a fork of a process with torch and PyBullet loaded. ``use_driver=True`` runs the
driver instead (any alias, portfolios included).
"""

from __future__ import annotations

import atexit
import contextlib
import importlib.util
import json
import os
import resource
import select
import signal
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

from vlinbt import interrupts
from vlinbt.errors import PlanningError, ResourceError

__all__ = ["DownwardResult", "FastDownward", "downward_dir", "parse_plan_text"]

# The search options behind the driver's ``--alias lama-first`` (driver/aliases.py, Fast Downward 26.6).
_ALIASES: dict[str, list[str]] = {
    "lama-first": [
        "--search",
        "let(hlm, eval_modify_costs(landmark_sum(lm_factory=lm_reasonable_orders_hps(lm_rhw()),pref=false),"
        "cost_type=one),let(hff, eval_modify_costs(ff(),cost_type=one),"
        "lazy_greedy([hff,hlm],preferred=[hff,hlm],cost_type=one,reopen_closed=false)))",
    ],
    "astar-lmcut": ["--search", "astar(lmcut())"],
}

# Exit codes of driver/returncodes.py.
_PLAN_FOUND = {0, 1, 2, 3}  # 1-3: a plan was written, then a limit hit
_UNSOLVABLE = {10, 11, 12, 13}
_TIMEOUT = {21, 23, 24, -signal.SIGXCPU, -signal.SIGKILL}
_OUT_OF_MEMORY = {20, 22}
TRANSLATORS = ("warm", "process")
_SERVER = Path(__file__).with_name("downward_server.py")


def downward_dir() -> Path:
    """The ``downward`` folder inside the installed up-fast-downward package."""
    # find_spec, not import: importing up_fast_downward pulls in unified_planning (about 1 s).
    spec = importlib.util.find_spec("up_fast_downward")
    if spec is None or not spec.submodule_search_locations:
        raise PlanningError("Fast Downward is not installed (pip install up-fast-downward)")
    return Path(next(iter(spec.submodule_search_locations))) / "downward"


@dataclass
class DownwardResult:
    """What one planner call gave.

    status: "plan", "unsolvable", "timeout", "memory" or "error".
    plan:   [(action, [args...]), ...] when status is "plan".
    """

    status: str
    plan: list[tuple[str, list[str]]] = field(default_factory=list)
    exit_code: int | None = None
    message: str = ""
    translate_ms: float = 0.0
    search_ms: float = 0.0
    cpu_ms: float = 0.0  # CPU time of the translator and search children: about the wall time when quiet


def parse_plan_text(text: str) -> list[tuple[str, list[str]]]:
    """Parse a ``sas_plan`` file: one ``(action arg ...)`` a line, ``;`` comments."""
    plan = []
    for line in text.splitlines():
        line = line.split(";", 1)[0].strip()
        if not line:
            continue
        if not (line.startswith("(") and line.endswith(")")):
            raise PlanningError(f"unreadable line in Fast Downward's plan file: {line!r}")
        name, *args = line[1:-1].split()
        plan.append((name, args))
    return plan


def _tail(path: Path, limit: int = 4000) -> str:
    try:
        with open(path, "rb") as fh:
            fh.seek(0, os.SEEK_END)
            size = fh.tell()
            fh.seek(max(0, size - limit))
            return fh.read().decode("utf-8", "replace")
    except OSError:
        return ""


def _planner_env(python_path: Path | None = None) -> dict[str, str]:
    """The planner's environment: nothing of ours, least of all an API key; the translator's folder."""
    env = {k: v for k, v in os.environ.items() if not k.startswith("VLINBT_LLM")}
    if python_path is not None:
        env["PYTHONPATH"] = os.pathsep.join(p for p in (str(python_path), env.get("PYTHONPATH", "")) if p)
    return env


class _WarmServer:
    """The client of one ``downward_server.py`` process (see the module docstring), one per vlinbt
    process and translator folder (``of``); a call at a time (a lock)."""

    _servers: dict[tuple[int, Path], _WarmServer] = {}
    _servers_lock = threading.Lock()

    @classmethod
    def of(cls, translate_dir: Path, search_bin: Path) -> _WarmServer:
        key = (os.getpid(), translate_dir)  # a forked vlinbt process starts a server of its own
        with cls._servers_lock:
            server = cls._servers.get(key)
            if server is None or server.proc.poll() is not None:
                server = cls._servers[key] = cls(translate_dir, search_bin)
            return server

    def __init__(self, translate_dir: Path, search_bin: Path) -> None:
        self.lock = threading.Lock()
        self.buffer = b""
        self.ready = False
        self.last_cpu_s = 0.0  # the last child's CPU time
        self.proc = subprocess.Popen(
            [sys.executable, str(_SERVER), str(search_bin)],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            start_new_session=True,  # a terminal's Ctrl-C goes to vlinbt alone
            env=_planner_env(translate_dir),
        )
        atexit.register(self.close)

    def close(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()

    def _line(self, deadline: float) -> str | None:
        """The server's next line, None past ``deadline``; EOFError if the server is gone."""
        fd = self.proc.stdout.fileno()
        while b"\n" not in self.buffer:
            remaining = deadline - time.perf_counter()
            if remaining <= 0 or not select.select([fd], [], [], remaining)[0]:
                return None
            chunk = os.read(fd, 4096)
            if not chunk:
                raise EOFError("the translator server ended")
            self.buffer += chunk
        line, self.buffer = self.buffer.split(b"\n", 1)
        return line.decode()

    def translate(
        self, folder: Path, deadline: float, limits: tuple[int, int, int], search: list[str] | None = None
    ) -> int | None:
        """Translate ``folder``'s PDDL files, or run the search binary with the options ``search`` on its
        ``output.sas``: the exit code, None past ``deadline``. EOFError/OSError if the server is gone (the caller falls back to
        a process of its own)."""
        with self.lock:
            if not self.ready:
                first = self._line(deadline)
                if first is None:
                    return None  # still starting at the deadline: a timeout, the server goes on
                if first != "ready":
                    raise EOFError("the Fast Downward server did not start")
                self.ready = True
            request = {"folder": str(folder), "limits": list(limits), "search": search}
            self.proc.stdin.write(json.dumps(request).encode() + b"\n")
            self.proc.stdin.flush()
            pid = None
            try:
                pid = int(self._line(time.perf_counter() + 5.0).split()[1])
                answer = self._line(deadline)
                if answer is None:  # past the deadline: stop that translation, keep the server
                    os.kill(pid, signal.SIGKILL)
                    if self._line(time.perf_counter() + 5.0) is None:  # no answer: start afresh next time
                        self.close()
                    return None
                _, code, *cpu = answer.split()
                self.last_cpu_s = float(cpu[0]) if cpu else 0.0
                return int(code)
            except BaseException:  # an interrupt or a broken server: no translation left running
                if pid is not None:
                    with contextlib.suppress(OSError):
                        os.kill(pid, signal.SIGKILL)
                self.close()
                raise


class FastDownward:
    """A configured planner: ``solve(domain_text, problem_text) -> DownwardResult``.

    alias:          "lama-first" (default) or another driver alias (then the driver is used).
    search:         explicit ``--search`` string, overriding the alias.
    time_limit_s:   wall-clock limit for the whole call; CPU limit per component as a backstop.
    memory_limit_mb: address-space limit per component.
    output_limit_mb: largest file a component may write (SAS file, logs, plan).
    translator:     "warm" (a warm server forks each translation and search) or "process" (a process each).
    """

    def __init__(
        self,
        alias: str = "lama-first",
        search: str | None = None,
        time_limit_s: float = 10.0,
        memory_limit_mb: int = 2048,
        output_limit_mb: int = 64,
        use_driver: bool = False,
        translator: str = "warm",
    ) -> None:
        if translator not in TRANSLATORS:
            raise PlanningError(f"FastDownward: translator must be one of {TRANSLATORS}, not {translator!r}")
        self.translator = translator
        self._cpu_s = 0.0  # the children's CPU time in the current solve
        self.last_cpu_ms = 0.0  # the last solve's (DownwardResult.cpu_ms)
        self.alias = alias
        self.search = search
        self.time_limit_s = time_limit_s
        self.memory_limit_mb = memory_limit_mb
        self.output_limit_mb = output_limit_mb
        self.use_driver = use_driver or (search is None and alias not in _ALIASES)
        root = downward_dir()
        self.driver = root / "fast-downward.py"
        self.search_bin = root / "builds" / "release" / "bin" / "downward"
        self.translate_dir = root / "builds" / "release" / "bin"
        if not self.search_bin.exists():
            raise PlanningError(f"Fast Downward search binary missing: {self.search_bin}")
        if translator == "warm" and not self.use_driver:
            _WarmServer.of(
                self.translate_dir, self.search_bin
            )  # starts now: its imports overlap what comes first

    def _limits(self, seconds: float):
        mem = self.memory_limit_mb * 1024 * 1024
        out = self.output_limit_mb * 1024 * 1024
        cpu = max(1, int(seconds) + 1)

        def apply() -> None:  # runs in the child between fork and exec
            resource.setrlimit(resource.RLIMIT_AS, (mem, mem))
            resource.setrlimit(resource.RLIMIT_FSIZE, (out, out))
            resource.setrlimit(resource.RLIMIT_CPU, (cpu, cpu + 1))

        return apply

    def _run(
        self,
        cmd: list[str],
        cwd: Path,
        log: Path,
        deadline: float,
        stdin_path: Path | None = None,
        python_path: Path | None = None,
    ):
        remaining = deadline - time.perf_counter()
        if remaining <= 0:
            return None
        env = _planner_env(python_path)
        with open(log, "wb") as out, open(stdin_path or os.devnull, "rb") as inp:
            try:
                rc = subprocess.run(
                    cmd,
                    cwd=cwd,
                    stdin=inp,
                    stdout=out,
                    stderr=subprocess.STDOUT,
                    timeout=remaining,
                    preexec_fn=self._limits(remaining),
                    # its own session: a terminal's Ctrl-C goes to vlinbt alone, which then stops the child
                    start_new_session=True,
                    env=env,
                    check=False,
                ).returncode
            except subprocess.TimeoutExpired:
                rc = None
            except subprocess.SubprocessError as exc:  # e.g. the limits could not be applied in the child
                interrupts.check()
                raise PlanningError(f"cannot start Fast Downward: {exc}") from None
        interrupts.check()  # a stop request that arrived while the child ran ends the run here
        return rc

    def solve(self, domain_text: str, problem_text: str) -> DownwardResult:
        """Plan; never raises for a bad problem (the status says what happened)."""
        self._cpu_s = 0.0
        res = self._solve(domain_text, problem_text)
        res.cpu_ms = self.last_cpu_ms = self._cpu_s * 1000
        return res

    def _solve(self, domain_text: str, problem_text: str) -> DownwardResult:
        t0 = time.perf_counter()
        deadline = t0 + self.time_limit_s
        try:
            tmp_dir = tempfile.TemporaryDirectory(prefix="vlinbt-fd-")
        except OSError as exc:
            raise ResourceError(f"cannot create Fast Downward's work folder: {exc.strerror or exc}") from None
        with tmp_dir as tmp:
            d = Path(tmp)
            try:
                # errors="replace": a lone surrogate (valid in JSON, not in UTF-8) must not crash the write
                (d / "domain.pddl").write_text(domain_text, encoding="utf-8", errors="replace")
                (d / "problem.pddl").write_text(problem_text, encoding="utf-8", errors="replace")
            except OSError as exc:
                raise ResourceError(
                    f"cannot write Fast Downward's input files in {d.parent}: {exc.strerror or exc}"
                ) from None
            if self.use_driver:
                opts = ["--search", self.search] if self.search else ["--alias", self.alias]
                cmd = [sys.executable, str(self.driver), *opts, "domain.pddl", "problem.pddl"]
                rc = self._run(cmd, d, d / "driver.log", deadline)
                res = self._finish(rc, d, d / "driver.log")
                res.search_ms = (time.perf_counter() - t0) * 1000
                return res
            rc = self._translate(d, deadline)
            t1 = time.perf_counter()
            if rc != 0 or not (d / "output.sas").exists():
                res = self._finish(rc, d, d / "translate.log", translator=True)
                res.translate_ms = (t1 - t0) * 1000
                return res
            search = ["--search", self.search] if self.search else _ALIASES[self.alias]
            rc = self._in_server_or_process([*search, "--internal-plan-file", "sas_plan"], d, deadline)
            res = self._finish(rc, d, d / "search.log")
            res.translate_ms = (t1 - t0) * 1000
            res.search_ms = (time.perf_counter() - t1) * 1000
            return res

    def _translate(self, d: Path, deadline: float) -> int | None:
        """The translator's exit code on ``d``'s PDDL files (None past ``deadline``)."""
        return self._in_server_or_process(None, d, deadline)

    def _in_server_or_process(self, search: list[str] | None, d: Path, deadline: float) -> int | None:
        """Run the search binary with the options ``search`` on ``d/output.sas`` (``None``: the translator on ``d``'s PDDL
        files): its exit code, None past ``deadline``. In the warm server, or in a process of its own
        (``translator="process"``, or when the server is gone)."""
        if self.translator == "warm":
            remaining = deadline - time.perf_counter()
            if remaining <= 0:
                return None
            limits = (max(1, int(remaining) + 1), self.memory_limit_mb << 20, self.output_limit_mb << 20)
            server = _WarmServer.of(self.translate_dir, self.search_bin)
            try:
                rc = server.translate(d, deadline, limits, search)
            except (EOFError, OSError, ValueError, IndexError, AttributeError):
                pass  # the server is gone or garbled its answer: a process of its own, as below
            else:
                self._cpu_s += server.last_cpu_s
                interrupts.check()
                return rc
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        if search is not None:
            cmd = [str(self.search_bin), *search]
            rc = self._run(cmd, d, d / "search.log", deadline, stdin_path=d / "output.sas")
        else:
            rc = self._run(
                [sys.executable, "-m", "fast_downward.translate", "domain.pddl", "problem.pddl"],
                d,
                d / "translate.log",
                deadline,
                python_path=self.translate_dir,  # the translator bundled with this search binary, as the driver does
            )
        after = resource.getrusage(resource.RUSAGE_CHILDREN)  # this process's other children too, if any
        self._cpu_s += after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime
        return rc

    def _finish(self, rc: int | None, d: Path, log: Path, translator: bool = False) -> DownwardResult:
        if rc is None:
            return DownwardResult("timeout", message=f"Fast Downward ran past {self.time_limit_s:g} s")
        # The translator exits 0 on "goal unreachable" after writing a trivially unsolvable task, and
        # the search then reports 11/12, so the status comes from the exit code.
        if rc in _PLAN_FOUND and (d / "sas_plan").exists():
            return DownwardResult("plan", parse_plan_text((d / "sas_plan").read_text()), exit_code=0)
        if rc in _UNSOLVABLE:
            return DownwardResult(
                "unsolvable", exit_code=rc, message="Fast Downward proved the goal unreachable"
            )
        if rc in _TIMEOUT:
            return DownwardResult(
                "timeout", exit_code=rc, message=f"Fast Downward ran out of time (exit {rc})"
            )
        if rc in _OUT_OF_MEMORY:
            return DownwardResult(
                "memory",
                exit_code=rc,
                message=f"Fast Downward ran out of memory (limit {self.memory_limit_mb} MB)",
            )
        what = "translator" if translator else "planner"
        tail = _tail(log)
        if "MemoryError" in tail or "failed to map segment" in tail or "std::bad_alloc" in tail:
            return DownwardResult(
                "memory",
                exit_code=rc,
                message=f"Fast Downward {what} ran out of memory (limit {self.memory_limit_mb} MB)",
            )
        lines = [ln for ln in tail.splitlines() if ln.strip()]
        detail = " | ".join(lines[-6:])
        return DownwardResult(
            "error", exit_code=rc, message=f"Fast Downward {what} failed (exit {rc}): {detail}"
        )
