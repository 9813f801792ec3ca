"""A real ``backend serve`` process on a free loopback port."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import httpx

BACKEND = str(Path(sys.executable).with_name("backend"))


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def port_is_free(port: int) -> bool:
    with socket.socket() as sock:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            sock.bind(("127.0.0.1", port))
        except OSError:
            return False
        return True


class LiveServer:
    def __init__(self, env: dict[str, str], workers: int = 1) -> None:
        self.port = free_port()
        self.env = {**os.environ, **env}
        self.workers = workers
        self.process: subprocess.Popen | None = None
        self.url = f"http://127.0.0.1:{self.port}"
        self.command: list[str] | None = None
        """What runs instead of ``backend serve`` (a bench's reference server), if set."""

    def start(self, timeout: float = 60.0) -> LiveServer:
        command = self.command or [BACKEND, "serve", "--port", str(self.port), "--workers",
                                   str(self.workers)]
        # a file, not a pipe: a server that logs more than a pipe holds (a warning per
        # refused connection under overload) would block on a full pipe nobody reads
        self.log = tempfile.TemporaryFile()  # noqa: SIM115 (lives as long as the server)
        self.process = subprocess.Popen(
            command, env=self.env, stdout=subprocess.DEVNULL, stderr=self.log,
            start_new_session=True)
        deadline = time.time() + timeout
        while time.time() < deadline:
            if self.process.poll() is not None:
                self.log.seek(0)
                raise RuntimeError(f"server exited: {self.log.read().decode()[-2000:]}")
            try:
                if httpx.get(self.url + "/healthz", timeout=1).status_code == 200:
                    return self
            except httpx.HTTPError:
                pass
            time.sleep(0.2)
        self.kill()
        raise RuntimeError("server did not become healthy")

    def kill(self) -> None:
        """SIGKILL the server and all its workers at once: no shutdown handlers run."""
        if self.process and self.process.poll() is None:
            os.killpg(self.process.pid, signal.SIGKILL)
            self.process.wait()

    def kill_master(self, port_free_within_s: float = 10.0) -> bool:
        """SIGKILL the master process only (its workers must die with it); True once the port
        is free again within ``port_free_within_s``."""
        os.kill(self.process.pid, signal.SIGKILL)
        self.process.wait()
        deadline = time.monotonic() + port_free_within_s
        while not port_is_free(self.port) and time.monotonic() < deadline:
            time.sleep(0.2)
        return port_is_free(self.port)

    def restarted(self, workers: int | None = None) -> LiveServer:
        """A new server on this one's port (not started)."""
        server = LiveServer(self.env, workers=self.workers if workers is None else workers)
        server.port, server.url = self.port, self.url
        return server

    def stop(self, sig: int = signal.SIGTERM) -> None:
        if self.process and self.process.poll() is None:
            self.process.send_signal(sig)
            try:
                self.process.wait(timeout=20)
            except subprocess.TimeoutExpired:
                self.kill()


def server_env(settings) -> dict[str, str]:
    env = {"ENVIRONMENT": "test", "SECRET_KEY": settings.secret_key,
           "DATA_DIR": str(settings.data_dir), "DATABASE_URL": settings.resolved_database_url}
    env["SESSION_STARTS_PER_MINUTE"] = str(settings.session_starts_per_minute)
    if settings.completion_redirect_url:
        env["COMPLETION_REDIRECT_URL"] = settings.completion_redirect_url
    return env


def serve_with_runs(settings, runs) -> LiveServer:
    """A live server over a migrated database holding ``runs`` (imported run directories)."""
    from backend.db import make_engine, session_factory
    from backend.importer import import_run
    from backend.migrate import upgrade_to_head

    engine = make_engine(settings.resolved_database_url)
    upgrade_to_head(engine)
    with session_factory(engine)() as session:
        for run in runs:
            import_run(session, run, settings.replays_dir)
    engine.dispose()
    return LiveServer(server_env(settings))
