# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""One process wrapper for the tests, the benchmarks and the soak harness.

:class:`Process` starts a node (``python -m MODULE --ros-args ...``) or any command as a
subprocess with the ROS environment of :func:`ros_env` (DDS discovery on this host only, a
domain id of its own), sends its output to files in a log folder (or to pipes drained by
threads), waits for a line of its output or for its exit, sends it SIGINT / SIGTERM / SIGKILL,
and reads its CPU time and peak resident set from ``/proc`` while it runs (``/proc/<pid>/stat``,
``VmHWM``) and its CPU time from its own rusage when it is reaped (``os.wait4``).

Where it lives, and why not in the package: it is a harness, not a product utility. It kills
what it started when a test or a benchmark fails, reaps with rusage and polls ``/proc`` for the
benchmarks' figures; the product's executables have their own process handling
(``deepc_ros.nodes.common.run_node``: signals, orderly shutdown) and ``scripts/run_demo.sh``
starts the nodes from the shell, so no installed code would use it. ``tools/`` is therefore a
top-level folder of the repository that is never installed (``setup.py`` excludes it), like
``tests/`` and ``bench/``: ``bench`` imports it as ``tools.process`` (the benchmark runs from
the repository root, ``python -m bench``, so the root is on ``sys.path`` whenever ``bench`` is
importable), the tests and the soak harness through ``tests/rosutil.py`` and ``tests/soak.py``,
which put the repository root on ``sys.path``.

Only processes started here are ever signalled, by their pid, and only while they are not
reaped (a reaped pid may belong to somebody else by then).
"""
from __future__ import annotations

import os
import random
import re
import signal as _signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import IO, Dict, List, Mapping, Optional, Sequence, Union

ROOT = Path(__file__).resolve().parents[1]
#: The only discovery range any process of the tests and benchmarks uses: nothing leaves loopback.
DISCOVERY_RANGE = "LOCALHOST"
CLK_TCK = os.sysconf("SC_CLK_TCK")
_MEMORY_POLL_S = 0.02


# --------------------------------------------------------------------------------------------
# The ROS environment
# --------------------------------------------------------------------------------------------

def _domain_ids() -> range:
    """The domain ids to draw from: ``DEEPC_ROS_TEST_DOMAINS=FIRST-LAST`` or 1..100.

    Two suites that run side by side on one host give each other disjoint ranges.
    """
    text = os.environ.get("DEEPC_ROS_TEST_DOMAINS", "").strip()
    if not text:
        return range(1, 101)
    match = re.fullmatch(r"(\d+)-(\d+)", text)
    if not match or not 0 <= int(match[1]) <= int(match[2]) <= 232 \
            or int(match[2]) - int(match[1]) < 7:
        raise ValueError(f"DEEPC_ROS_TEST_DOMAINS={text!r}: expected FIRST-LAST with "
                         f"0 <= FIRST, LAST <= 232 and at least 8 ids")
    return range(int(match[1]), int(match[2]) + 1)


#: Domain ids the tests and benchmarks draw from (1..100 unless ``DEEPC_ROS_TEST_DOMAINS``
#: names others); a pytest-xdist worker draws from its own share of them, so that two workers
#: never pick the same domain.
DOMAIN_IDS = _domain_ids()
_drawn: List[int] = []


def fresh_domain_id() -> int:
    """A ROS domain id (1..100) this process has not used lately.

    So parallel runs never cross-talk: random, from this pytest-xdist worker's share of the ids
    when there are workers.

    Returns
    -------
    int
        The domain id.
    """
    ids = list(DOMAIN_IDS)
    worker, workers = os.environ.get("PYTEST_XDIST_WORKER", ""), os.environ.get(
        "PYTEST_XDIST_WORKER_COUNT", "")
    if worker.startswith("gw") and workers.isdigit() and int(workers) > 1:
        ids = ids[int(worker[2:]) % int(workers)::int(workers)]
    # Not one of the last few drawn: a node of the previous test may still be leaving the graph.
    fresh = [d for d in ids if d not in _drawn[-(len(ids) // 2):]]
    domain = random.choice(fresh)
    _drawn.append(domain)
    return domain


def ros_env(domain_id: int, base: Optional[Mapping[str, str]] = None) -> Dict[str, str]:
    """The environment of an rclpy process: loopback discovery and the given domain.

    Parameters
    ----------
    domain_id : int
        ``ROS_DOMAIN_ID`` (1..232; :func:`fresh_domain_id` picks one).
    base : mapping, optional
        The environment to start from (default: this process's).

    Returns
    -------
    dict
        ``base`` with ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``, ``ROS_DOMAIN_ID``, no
        ``ROS_STATIC_PEERS`` and ``PYTHONUNBUFFERED=1`` (log lines arrive as they are written).

    Raises
    ------
    ValueError
        If ``domain_id`` is not an integer in 0..232.
    """
    if isinstance(domain_id, bool) or not isinstance(domain_id, int) or not 0 <= domain_id <= 232:
        raise ValueError(f"domain_id {domain_id!r}: expected an integer in 0..232")
    env = dict(os.environ if base is None else base)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = DISCOVERY_RANGE
    env["ROS_DOMAIN_ID"] = str(domain_id)
    env.pop("ROS_STATIC_PEERS", None)
    env["PYTHONUNBUFFERED"] = "1"
    return env


def executable(name: str) -> str:
    """A console script of the venv this Python runs in (``plant_node``, ``deepc-ros``, ...).

    Parameters
    ----------
    name : str
        The script's name.

    Returns
    -------
    str
        Its path beside ``sys.executable`` if it exists there, else ``name`` (found on PATH).
    """
    path = Path(sys.executable).parent / name
    return str(path) if path.exists() else name


def node_argv(module: str, ros_args: Sequence[str] = (), args: Sequence[str] = ()) -> List[str]:
    """The command line of a node module: ``python -m MODULE ARGS --ros-args ROS_ARGS``.

    Parameters
    ----------
    module : str
        E.g. ``deepc_ros.nodes.plant_node``.
    ros_args : sequence of str
        What follows ``--ros-args`` (``-p name:=value``, ``--params-file F``, ``-r a:=b``).
    args : sequence of str
        Arguments of the node's own command line, before ``--ros-args``.

    Returns
    -------
    list of str
        The command line.
    """
    argv = [sys.executable, "-m", module, *args]
    return argv + ["--ros-args", *ros_args] if ros_args else argv


# --------------------------------------------------------------------------------------------
# /proc
# --------------------------------------------------------------------------------------------

def _stat_fields(path: str) -> List[str]:
    with open(path) as f:
        text = f.read()
    return text[text.rindex(")") + 2:].split()  # the command name may hold spaces


def proc_state(pid: int) -> Optional[str]:
    """The state letter of a process (``R``, ``S``, ``Z`` for a zombie, ...).

    Parameters
    ----------
    pid : int
        A process id.

    Returns
    -------
    str or None
        The state from ``/proc/<pid>/stat``; None if there is no such process.
    """
    try:
        return _stat_fields(f"/proc/{pid}/stat")[0]
    except (FileNotFoundError, ProcessLookupError, ValueError, IndexError):
        return None


def proc_cpu_s(pid: int, tid: Optional[int] = None) -> float:
    """User + system CPU seconds of a live process (or of one of its threads).

    Parameters
    ----------
    pid : int
        The process.
    tid : int, optional
        A thread of it (``pid`` itself: the main thread); default the whole process.

    Returns
    -------
    float
        utime + stime from ``/proc/<pid>/stat`` (``/proc/<pid>/task/<tid>/stat``).

    Raises
    ------
    OSError
        If the process (thread) does not exist.
    """
    path = f"/proc/{pid}/stat" if tid is None else f"/proc/{pid}/task/{tid}/stat"
    fields = _stat_fields(path)
    return (int(fields[11]) + int(fields[12])) / CLK_TCK  # utime, stime (fields 14, 15)


def proc_hwm_mb(pid: int) -> float:
    """Peak resident set (``VmHWM``) of a live process, MiB.

    Parameters
    ----------
    pid : int
        The process.

    Returns
    -------
    float
        VmHWM in MiB; 0 once its memory is gone (a zombie).

    Raises
    ------
    OSError
        If the process does not exist.
    """
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024.0
    return 0.0


# --------------------------------------------------------------------------------------------
# The wrapper
# --------------------------------------------------------------------------------------------

class ProcessExited(RuntimeError):
    """The process ended before what was waited for happened."""


class BudgetExceeded(AssertionError):
    """The process ran longer than its budget (it was killed)."""


class _Drain(threading.Thread):
    """Reads a pipe to its end so that the process never blocks on a full pipe."""

    def __init__(self, pipe: IO[bytes]) -> None:
        super().__init__(daemon=True)
        self.pipe = pipe
        self.chunks: List[bytes] = []

    def run(self) -> None:
        for line in iter(self.pipe.readline, b""):
            self.chunks.append(line)
        self.pipe.close()

    def text(self) -> str:
        return b"".join(self.chunks).decode(errors="replace")


class Process:
    """A started subprocess: its logs, its signals, its exit, its CPU and memory.

    Parameters
    ----------
    argv : sequence of str
        The command line (:func:`node_argv` for a node module; :meth:`node` does both).
    env : mapping, optional
        Its environment (:func:`ros_env` for an rclpy process); default this process's.
    name : str, optional
        Its name in messages and log files (default the program's name).
    log_dir : path, optional
        Folder for ``<name>.stdout`` and ``<name>.stderr``; None: pipes drained by threads.
    cwd : path, optional
        Its working directory.
    new_session : bool
        Start it in a session of its own (a terminal's Ctrl-C does not reach it; the
        benchmarks' processes each get their own CPU share under autogroup scheduling).
    budget_s : float, optional
        Wall seconds it may live: :meth:`alive` kills it and raises :class:`BudgetExceeded`
        after that.
    watch_memory : bool
        Poll ``VmHWM`` every 20 ms while it lives (:attr:`peak_rss_mb`): ``ru_maxrss`` of a
        child is no use here, Linux carries the parent's high-water mark over fork and exec.

    Attributes
    ----------
    proc : subprocess.Popen
        The process (``proc.returncode`` is set once it is reaped here).
    pid : int
    returncode : int or None
        Exit code once reaped (negative: killed by that signal).
    cpu_s_total : float
        User + system CPU seconds from its rusage once reaped here (NaN before).
    peak_rss_mb : float
        The highest ``VmHWM`` seen (:meth:`sample_memory`, ``watch_memory``).
    wall_s : float
        Seconds from the start to the reaping (NaN before).
    """

    def __init__(self, argv: Sequence[str], *, env: Optional[Mapping[str, str]] = None,
                 name: Optional[str] = None, log_dir: Union[str, Path, None] = None,
                 cwd: Union[str, Path, None] = None, new_session: bool = True,
                 budget_s: Optional[float] = None, watch_memory: bool = False) -> None:
        self.argv = [str(a) for a in argv]
        self.name = name or Path(self.argv[0]).name
        self.budget_s = budget_s
        self.stdout_path: Optional[Path] = None
        self.stderr_path: Optional[Path] = None
        self._drains: Dict[str, _Drain] = {}
        self._lock = threading.Lock()
        self.returncode: Optional[int] = None
        self.cpu_s_total = float("nan")
        self.peak_rss_mb = 0.0
        self.wall_s = float("nan")
        if log_dir is not None:
            self.stdout_path = Path(log_dir) / f"{self.name}.stdout"
            self.stderr_path = Path(log_dir) / f"{self.name}.stderr"
            # The child keeps its own descriptors: ours are closed once it has them.
            with open(self.stdout_path, "wb") as out, open(self.stderr_path, "wb") as err:
                self.started = time.monotonic()
                self.proc = subprocess.Popen(self.argv, env=None if env is None else dict(env),
                                             cwd=None if cwd is None else str(cwd),
                                             stdin=subprocess.DEVNULL, stdout=out, stderr=err,
                                             start_new_session=new_session)
        else:
            self.started = time.monotonic()
            self.proc = subprocess.Popen(self.argv, env=None if env is None else dict(env),
                                         cwd=None if cwd is None else str(cwd),
                                         stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                                         stderr=subprocess.PIPE, start_new_session=new_session)
            for stream, pipe in (("stdout", self.proc.stdout), ("stderr", self.proc.stderr)):
                self._drains[stream] = _Drain(pipe)
                self._drains[stream].start()
        self.pid = self.proc.pid
        if watch_memory:
            threading.Thread(target=self._watch_memory, daemon=True).start()

    @classmethod
    def node(cls, module: str, ros_args: Sequence[str] = (), *, args: Sequence[str] = (),
             name: Optional[str] = None, **kwargs) -> "Process":
        """Start a node module: ``python -m MODULE ARGS --ros-args ROS_ARGS``.

        Parameters
        ----------
        module : str
            E.g. ``deepc_ros.nodes.recorder_node``.
        ros_args : sequence of str
            What follows ``--ros-args``.
        args : sequence of str
            The node's own arguments, before ``--ros-args``.
        name : str, optional
            Default: the module's last part (``recorder_node``).
        **kwargs
            As for :class:`Process` (``env``, ``log_dir``, ``budget_s``, ...).

        Returns
        -------
        Process
            The started node.
        """
        return cls(node_argv(module, ros_args, args), name=name or module.rsplit(".", 1)[-1],
                   **kwargs)

    # -- exit ---------------------------------------------------------------------------------
    def poll(self) -> Optional[int]:
        """Reap the process if it has exited (its rusage with it); its exit code, else None.

        Returns
        -------
        int or None
            The exit code (negative: the signal that ended it); None while it runs.
        """
        with self._lock:
            if self.returncode is None:
                if self.proc.returncode is not None:  # reaped by a direct proc.wait()
                    self._reaped(self.proc.returncode, float("nan"))
                else:
                    try:
                        pid, status, ru = os.wait4(self.pid, os.WNOHANG)
                    except ChildProcessError:  # reaped elsewhere: its status is Popen's
                        self._reaped(self.proc.wait(), float("nan"))
                    else:
                        if pid != 0:
                            self._reaped(os.waitstatus_to_exitcode(status),
                                         ru.ru_utime + ru.ru_stime)
            return self.returncode

    def _reaped(self, code: int, cpu_s: float) -> None:
        self.returncode = code
        self.proc.returncode = code
        self.cpu_s_total = cpu_s
        self.wall_s = time.monotonic() - self.started

    def alive(self) -> bool:
        """Whether it still runs.

        Returns
        -------
        bool
            False once it has exited (it is reaped then).

        Raises
        ------
        BudgetExceeded
            If it outlived ``budget_s`` (it is killed first).
        """
        running = self.poll() is None
        if running and self.budget_s is not None \
                and time.monotonic() - self.started > self.budget_s:
            self.kill()
            raise BudgetExceeded(f"{self.name} ({' '.join(self.argv)}) exceeded its "
                                 f"{self.budget_s:g} s budget")
        return running

    def wait(self, timeout: Optional[float] = None, poll_s: float = 0.02) -> int:
        """Wait for the exit.

        Parameters
        ----------
        timeout : float, optional
            Seconds to wait (None: for ever).
        poll_s : float
            Polling interval.

        Returns
        -------
        int
            The exit code.

        Raises
        ------
        subprocess.TimeoutExpired
            If it still runs after ``timeout`` s (it is left running).
        """
        deadline = None if timeout is None else time.monotonic() + timeout
        while self.poll() is None:
            if deadline is not None and time.monotonic() > deadline:
                raise subprocess.TimeoutExpired(self.argv, timeout)
            time.sleep(poll_s)
        for drain in self._drains.values():
            drain.join(timeout=5.0)
        return self.returncode

    def reap(self, timeout: float) -> int:
        """Wait up to ``timeout`` s for the exit, then SIGKILL it; the exit code.

        Parameters
        ----------
        timeout : float
            Seconds to wait before the SIGKILL.

        Returns
        -------
        int
            The exit code (``-9`` if it had to be killed).
        """
        try:
            return self.wait(timeout)
        except subprocess.TimeoutExpired:
            self.signal(_signal.SIGKILL)
            return self.wait(10.0)

    def signal(self, sig: int) -> bool:
        """Send ``sig`` if it still runs (never to a reaped pid).

        Parameters
        ----------
        sig : int
            E.g. ``signal.SIGINT``.

        Returns
        -------
        bool
            Whether the signal was sent.
        """
        with self._lock:
            if self.returncode is not None or self.proc.returncode is not None:
                return False
            os.kill(self.pid, sig)  # unreaped: the pid is still ours (maybe a zombie)
            return True

    def stop(self, sig: int = _signal.SIGINT, timeout: float = 10.0) -> int:
        """Send ``sig`` and wait for the exit, SIGKILL after ``timeout`` s.

        Parameters
        ----------
        sig : int
            SIGINT (default) or SIGTERM: the nodes stop in order on both.
        timeout : float
            Seconds to wait before the SIGKILL.

        Returns
        -------
        int
            The exit code (``-9`` if it did not stop in time).
        """
        self.signal(sig)
        return self.reap(timeout)

    def kill(self) -> Optional[int]:
        """SIGKILL it if it still runs and reap it.

        Returns
        -------
        int or None
            The exit code; None if it could not be reaped within 10 s.
        """
        self.signal(_signal.SIGKILL)
        try:
            return self.wait(10.0)
        except subprocess.TimeoutExpired:
            return None

    # -- output ---------------------------------------------------------------------------------
    def text(self, stream: str = "stdout") -> str:
        """What it wrote so far to ``stream``.

        Parameters
        ----------
        stream : {"stdout", "stderr"}
            The stream read.

        Returns
        -------
        str
            The text (undecodable bytes replaced).

        Raises
        ------
        ValueError
            If ``stream`` is neither.
        """
        if stream not in ("stdout", "stderr"):
            raise ValueError(f"stream {stream!r}: expected 'stdout' or 'stderr'")
        if self._drains:
            return self._drains[stream].text()
        path = self.stdout_path if stream == "stdout" else self.stderr_path
        return path.read_text(errors="replace") if path.exists() else ""

    @property
    def stdout(self) -> str:
        """:meth:`text` of stdout."""
        return self.text("stdout")

    @property
    def stderr(self) -> str:
        """:meth:`text` of stderr."""
        return self.text("stderr")

    def wait_for_line(self, pattern: Union[str, "re.Pattern[str]"], timeout: float,
                      stream: str = "stderr", poll_s: float = 0.05) -> "re.Match[str]":
        """Wait until a line of its output matches ``pattern``.

        Parameters
        ----------
        pattern : str or compiled pattern
            A regular expression, searched in every line.
        timeout : float
            Seconds to wait.
        stream : {"stderr", "stdout"}
            Where to look (the nodes log to stderr).
        poll_s : float
            Polling interval.

        Returns
        -------
        re.Match
            The first match.

        Raises
        ------
        ProcessExited
            If it exits without writing such a line (with the end of its output).
        TimeoutError
            If no such line came within ``timeout`` s.
        """
        regex = re.compile(pattern, re.M) if isinstance(pattern, str) else pattern
        deadline = time.monotonic() + timeout
        while True:
            exited = self.poll() is not None
            if exited:
                for drain in self._drains.values():
                    drain.join(timeout=5.0)
            match = regex.search(self.text(stream))
            if match:
                return match
            if exited:
                raise ProcessExited(f"{self.name} exited {self.returncode} without a line "
                                    f"matching {regex.pattern!r}: {self.text(stream)[-1500:]}")
            if time.monotonic() > deadline:
                raise TimeoutError(f"{self.name}: no line matching {regex.pattern!r} within "
                                   f"{timeout:g} s")
            time.sleep(poll_s)

    # -- /proc ----------------------------------------------------------------------------------
    def cpu_s(self, main_thread: bool = False) -> float:
        """User + system CPU seconds used so far (live, from ``/proc``).

        Parameters
        ----------
        main_thread : bool
            Only its main thread's.

        Returns
        -------
        float
            CPU seconds.

        Raises
        ------
        OSError
            If it is no longer running (then see :attr:`cpu_s_total`).
        """
        return proc_cpu_s(self.pid, self.pid if main_thread else None)

    def sample_memory(self) -> float:
        """Read its ``VmHWM`` now into :attr:`peak_rss_mb` (nothing once it has exited).

        Returns
        -------
        float
            :attr:`peak_rss_mb`.
        """
        if self.returncode is None:
            try:
                self.peak_rss_mb = max(self.peak_rss_mb, proc_hwm_mb(self.pid))
            except (OSError, ValueError):
                pass  # exited between the check and the read
        return self.peak_rss_mb

    def _watch_memory(self) -> None:
        while self.returncode is None and proc_state(self.pid) not in ("Z", None):
            self.sample_memory()
            time.sleep(_MEMORY_POLL_S)

    # -- context --------------------------------------------------------------------------------
    def __enter__(self) -> "Process":
        return self

    def __exit__(self, *exc: object) -> None:
        self.kill()

    def __repr__(self) -> str:
        state = "running" if self.returncode is None else f"exited {self.returncode}"
        return f"Process({self.name}, pid {self.pid}, {state})"
