"""``maresim`` commands in processes of their own that start in milliseconds: each is forked from one server
process that has already imported maresim and loaded the compiled kernels the commands fly, instead of being a
fresh interpreter that spends 1-2 s of CPU on that before it runs (the kill tests start a run and kill it a
dozen times). The forked process runs ``maresim.cli.main`` with its arguments, as ``python -m maresim.cli``
does, in a process of its own: the tests still kill a real process at random times. What differs from a fresh
interpreter is only its start; a test about the start itself (a closed standard output, the cmdline) keeps
``subprocess``.

The server is single-threaded and has not imported matplotlib, so the run's figure worker is forked as it is
from the command (maresim.cli._figure_worker_start_method).
"""

from __future__ import annotations

import json
import os
import select
import signal
import subprocess
import sys
import time
from pathlib import Path

_SERVE = "import sys; sys.path.insert(0, {tests!r}); import forked_cli; forked_cli.serve({warm!r})"


class CliServer:
    """A running server (start it with :meth:`start`, end it with :meth:`close`)."""

    def __init__(self, process: subprocess.Popen) -> None:
        self._process = process
        self._exited: dict[int, int] = {}
        self._buffer = b""

    @classmethod
    def start(cls, warm: Path) -> CliServer:
        """A server warmed by running the mission file ``warm`` once (no figures) in a folder of its own."""
        code = _SERVE.format(tests=str(Path(__file__).parent), warm=str(warm))
        process = subprocess.Popen([sys.executable, "-c", code], stdin=subprocess.PIPE, stdout=subprocess.PIPE)
        server = cls(process)
        assert server._line().startswith(b"ready"), "the forked-CLI server did not start"
        return server

    def popen(self, *arguments: str, stdout: Path | None = None, stderr: Path | None = None) -> ForkedProcess:
        """``maresim ARGUMENTS`` forked, its standard streams into the files named (else /dev/null)."""
        request = {"argv": list(arguments), "cwd": os.getcwd(),
                   "stdout": None if stdout is None else str(stdout), "stderr": None if stderr is None else str(stderr)}
        self._process.stdin.write(json.dumps(request).encode() + b"\n")
        self._process.stdin.flush()
        while True:
            line = self._line()
            if line.startswith(b"started "):
                return ForkedProcess(self, int(line.split()[1]))
            self._note(line)

    def run(self, *arguments: str, timeout: float = 300.0) -> tuple[int, str, str]:
        """(exit code, stdout, stderr) of ``maresim ARGUMENTS`` run to its end."""
        folder = Path(os.environ.get("TMPDIR", "/tmp"))
        out, err = (folder / f"forked-cli-{os.getpid()}-{time.monotonic_ns()}.{name}" for name in ("out", "err"))
        process = self.popen(*arguments, stdout=out, stderr=err)
        try:
            code = process.wait(timeout)
            return code, out.read_text(), err.read_text()
        finally:
            out.unlink(missing_ok=True)
            err.unlink(missing_ok=True)

    def status(self, pid: int, timeout: float | None) -> int | None:
        """The exit status (as Popen's returncode) of a forked process, waiting at most ``timeout`` s for it."""
        deadline = None if timeout is None else time.monotonic() + timeout
        while pid not in self._exited:
            left = None if deadline is None else max(0.0, deadline - time.monotonic())
            if not self._buffer and not select.select([self._process.stdout], [], [], left)[0]:
                return None
            self._note(self._line())
        return self._exited[pid]

    def close(self) -> None:
        self._process.stdin.close()
        self._process.wait(30)

    def _note(self, line: bytes) -> None:
        kind, pid, code = line.split()
        assert kind == b"exited", line
        self._exited[int(pid)] = int(code)

    def _line(self) -> bytes:
        while b"\n" not in self._buffer:
            chunk = os.read(self._process.stdout.fileno(), 65536)
            assert chunk, "the forked-CLI server ended"
            self._buffer += chunk
        line, _, self._buffer = self._buffer.partition(b"\n")
        return line


class ForkedProcess:
    """What the tests use of subprocess.Popen: pid, poll, wait, send_signal, kill, returncode."""

    def __init__(self, server: CliServer, pid: int) -> None:
        self._server, self.pid, self.returncode = server, pid, None

    def poll(self) -> int | None:
        if self.returncode is None:
            self.returncode = self._server.status(self.pid, 0.0)
        return self.returncode

    def wait(self, timeout: float | None = None) -> int:
        if self.returncode is None:
            self.returncode = self._server.status(self.pid, timeout)
            if self.returncode is None:
                raise subprocess.TimeoutExpired(f"maresim (forked, pid {self.pid})", timeout)
        return self.returncode

    def send_signal(self, signum: int) -> None:
        if self.returncode is None:
            os.kill(self.pid, signum)

    def kill(self) -> None:
        self.send_signal(signal.SIGKILL)


# --- the server's side --------------------------------------------------------------------------------


def serve(warm: str) -> None:
    """Warm up, then fork a ``maresim`` for each request line on stdin; report each start and each exit."""
    import tempfile

    import maresim
    import maresim.cli  # noqa: F401

    with tempfile.TemporaryDirectory() as folder:
        maresim.run(warm, Path(folder) / "run", plots=False)
    requests, replies = sys.stdin.buffer.raw, sys.stdout.buffer
    wake_read, wake_write = os.pipe()
    os.set_blocking(wake_write, False)
    signal.set_wakeup_fd(wake_write)
    signal.signal(signal.SIGCHLD, lambda *_: None)
    replies.write(b"ready\n")
    replies.flush()
    pending = b""
    while True:
        readable = select.select([requests, wake_read], [], [])[0]
        if wake_read in readable:
            os.read(wake_read, 4096)
        _reap(replies)
        if requests in readable:
            chunk = os.read(requests.fileno(), 65536)
            if not chunk:
                return
            pending += chunk
            while b"\n" in pending:
                line, _, pending = pending.partition(b"\n")
                pid = _fork(json.loads(line), (requests.fileno(), replies.fileno(), wake_read, wake_write))
                replies.write(f"started {pid}\n".encode())
                replies.flush()
        _reap(replies)


def _reap(replies) -> None:
    while True:
        try:
            pid, status = os.waitpid(-1, os.WNOHANG)
        except ChildProcessError:
            return
        if pid == 0:
            return
        code = -os.WTERMSIG(status) if os.WIFSIGNALED(status) else os.WEXITSTATUS(status)
        replies.write(f"exited {pid} {code}\n".encode())
        replies.flush()


def _fork(request: dict, server_fds: tuple[int, ...]) -> int:
    pid = os.fork()
    if pid:
        return pid
    try:  # the child: the server's pipes and signal set-up gone, the request's streams and folder in place
        signal.set_wakeup_fd(-1)
        signal.signal(signal.SIGCHLD, signal.SIG_DFL)
        null = os.open(os.devnull, os.O_RDWR)
        os.dup2(null, 0)
        for fd, path in ((1, request["stdout"]), (2, request["stderr"])):
            os.dup2(null if path is None else os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644), fd)
        for fd in {*server_fds, null}:
            if fd > 2:
                os.close(fd)
        os.chdir(request["cwd"])
        sys.argv = ["maresim", *request["argv"]]
        from maresim.cli import main

        main()  # ends with os._exit
    finally:
        os._exit(1)
