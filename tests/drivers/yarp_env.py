"""A real YARP world for the driver tests: yarpserver + yarpdev fakeMotionControl.

Why a network namespace, and why a thread:
yarpserver registers the machine's external address whenever the machine has
an interface besides loopback, and the tests must talk over loopback only.
So the YARP processes and the YARP client must share a network namespace
that has nothing but ``lo``. Linux network namespaces belong to threads, not
processes: one dedicated worker thread calls ``unshare(CLONE_NEWNET)`` and
brings ``lo`` up; every process it starts (``yarpserver``, ``yarpdev``,
``ip``) is forked from that thread and inherits the namespace, and every
YARP call of the client runs on that thread too (so the threads YARP spawns
are in the namespace as well). The rest of the pytest process keeps its
normal network: nothing global changes, and no child pytest is needed.
``ThreadBoundArm`` forwards an arm's methods to that thread.

Processes are started with a private YARP configuration directory and ended by
their PID.
"""

from __future__ import annotations

import concurrent.futures
import ctypes
import os
import shutil
import signal
import subprocess
import tempfile
import time
from pathlib import Path

CLONE_NEWNET = 0x40000000
BOARD = "/teo/rightArm"
SKIP_NO_YARP = "YARP Python bindings not found; run scripts/install_yarp.sh"


def find_exe(name: str) -> str | None:
    """A YARP executable: next to this Python (venv bin), in YARP's prefix, or on PATH."""
    import sys

    candidates = [Path(sys.executable).parent / name]
    try:
        import yarp

        # <prefix>/lib/python3.X/site-packages/yarp.py -> <prefix>/bin
        candidates.append(Path(yarp.__file__).resolve().parents[3] / "bin" / name)
    except (ImportError, IndexError, TypeError):
        pass
    for c in candidates:
        if c.is_file() and os.access(c, os.X_OK):
            return str(c)
    return shutil.which(name)


def yarp_unavailable_reason() -> str | None:
    """Why the YARP tests cannot run here, or None when they can."""
    try:
        import yarp  # noqa: F401
    except ImportError:
        return SKIP_NO_YARP
    import yarp

    if not hasattr(yarp, "PolyDriver"):
        return SKIP_NO_YARP + " (the module named yarp is not YARP)"
    for exe in ("yarpserver", "yarpdev"):
        if find_exe(exe) is None:
            return f"{exe} not found (venv bin, YARP prefix, PATH); run scripts/install_yarp.sh in the active venv"
    if shutil.which("ip") is None:
        return "the ip command (iproute2) is needed to bring up loopback in the test namespace"
    if os.geteuid() != 0:
        return "a loopback-only network namespace for YARP needs root (unshare CLONE_NEWNET)"
    return None


class NetnsThread:
    """One worker thread living in a fresh, loopback-only network namespace."""

    def __init__(self):
        self._pool = concurrent.futures.ThreadPoolExecutor(1, thread_name_prefix="yarp-netns")
        self._pool.submit(self._enter).result(timeout=30)

    @staticmethod
    def _enter() -> None:
        libc = ctypes.CDLL(None, use_errno=True)
        if libc.unshare(CLONE_NEWNET) != 0:
            err = ctypes.get_errno()
            raise OSError(err, f"unshare(CLONE_NEWNET) failed: {os.strerror(err)}")
        subprocess.run(["ip", "link", "set", "lo", "up"], check=True)

    def call(self, fn, *args, timeout: float = 60.0, **kwargs):
        return self._pool.submit(fn, *args, **kwargs).result(timeout=timeout)

    def close(self) -> None:
        self._pool.shutdown(wait=True)


class YarpWorld:
    """yarpserver and a fakeMotionControl board on ``/teo/rightArm``, in a namespace."""

    def __init__(self, joints: int = 6):
        self.joints = joints
        self.ns = NetnsThread()
        self.conf_dir = Path(tempfile.mkdtemp(prefix="npst-yarp-conf-"))
        self.log_dir = self.conf_dir / "logs"
        self.log_dir.mkdir()
        # YARP 3.5 reads YARP_CONFIG_HOME (older releases YARP_CONF): set both,
        # for the children and for the in-process client.
        conf = {"YARP_CONF": str(self.conf_dir), "YARP_CONFIG_HOME": str(self.conf_dir)}
        self.env = dict(os.environ, **conf)
        self._old_env = {k: os.environ.get(k) for k in conf}
        os.environ.update(conf)
        self.server: subprocess.Popen | None = None
        self.board: subprocess.Popen | None = None
        try:
            self.server = self._spawn("yarpserver", [find_exe("yarpserver"), "--write"])
            self._wait(lambda: any(self.conf_dir.glob("*.conf")), "yarpserver to write its address", self.server)
            self.ns.call(self._client_init)
            self._wait(lambda: self.ns.call(self._check_network), "the name server to answer", self.server)
            self.start_board()
        except BaseException:
            self.close()
            raise

    # ------------------------------------------------------------ processes
    def _spawn(self, tag: str, argv: list[str]) -> subprocess.Popen:
        log = open(self.log_dir / f"{tag}.log", "ab")
        try:
            return self.ns.call(subprocess.Popen, argv, env=self.env, stdout=log, stderr=subprocess.STDOUT,
                                stdin=subprocess.DEVNULL)
        finally:
            log.close()

    def _wait(self, cond, what: str, proc: subprocess.Popen | None, timeout: float = 20.0) -> None:
        deadline = time.monotonic() + timeout
        while not cond():
            if proc is not None and proc.poll() is not None:
                raise RuntimeError(f"process {proc.args[0]} exited ({proc.returncode}) waiting for {what}; "
                                   f"logs in {self.log_dir}")
            if time.monotonic() > deadline:
                raise TimeoutError(f"timed out waiting for {what}; logs in {self.log_dir}")
            time.sleep(0.05)

    @staticmethod
    def _client_init() -> None:
        import yarp

        yarp.Network.init()

    @staticmethod
    def _check_network() -> bool:
        import yarp

        return bool(yarp.Network.checkNetwork(0.5))

    @staticmethod
    def _port_exists(name: str) -> bool:
        import yarp

        return bool(yarp.Network.exists(name, True))

    def start_board(self) -> None:
        """(Re)start yarpdev with a fake 6-joint board and wait for its ports."""
        self.stop_board()
        self.board = self._spawn("yarpdev", [
            find_exe("yarpdev"), "--device", "controlBoard_nws_yarp", "--subdevice", "fakeMotionControl",
            "--name", BOARD, "--GENERAL::Joints", str(self.joints),
        ])
        self._wait(lambda: self.ns.call(self._port_exists, f"{BOARD}/rpc:i")
                   and self.ns.call(self._port_exists, f"{BOARD}/state:o"),
                   f"{BOARD} ports", self.board)

    def board_alive(self) -> bool:
        return self.board is not None and self.board.poll() is None

    def kill_board(self) -> None:
        """SIGKILL yarpdev: the board's ports disappear."""
        if self.board is not None:
            os.kill(self.board.pid, signal.SIGKILL)
            self.board.wait(timeout=10)

    def freeze_board(self) -> None:
        """SIGSTOP yarpdev: ports stay registered, encoder data stops."""
        if self.board is not None:
            os.kill(self.board.pid, signal.SIGSTOP)

    def stop_board(self) -> None:
        if self.board is not None:
            _end(self.board)
            self.board = None

    def close(self) -> None:
        self.stop_board()
        if self.server is not None:
            _end(self.server)
            self.server = None
        try:
            self.ns.call(self._client_fini, timeout=10)
        except Exception:  # noqa: BLE001
            pass
        self.ns.close()
        for key, old in self._old_env.items():
            if old is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = old
        shutil.rmtree(self.conf_dir, ignore_errors=True)

    @staticmethod
    def _client_fini() -> None:
        import yarp

        yarp.Network.fini()


def _end(proc: subprocess.Popen) -> None:
    """End a child by its PID: SIGCONT (if stopped), SIGTERM, then SIGKILL."""
    if proc.poll() is not None:
        return
    for sig in (signal.SIGCONT, signal.SIGTERM):
        try:
            os.kill(proc.pid, sig)
        except ProcessLookupError:
            return
    try:
        proc.wait(timeout=5)
    except subprocess.TimeoutExpired:
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=5)


class ThreadBoundArm:
    """Runs every method of a YARP arm on the namespace thread."""

    def __init__(self, arm, ns: NetnsThread):
        object.__setattr__(self, "_arm", arm)
        object.__setattr__(self, "_ns", ns)

    def __getattr__(self, name):
        value = self._ns.call(getattr, self._arm, name)
        if callable(value):
            return lambda *a, **k: self._ns.call(value, *a, **k)
        return value

    def __enter__(self):
        self._ns.call(self._arm.__enter__)
        return self

    def __exit__(self, *exc):
        return self._ns.call(self._arm.__exit__, *exc)
