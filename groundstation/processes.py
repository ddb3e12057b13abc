"""Starting and stopping the programs of a mission as one group.

``skyscout run`` starts a Zenoh router, the SITL and N companions as separate processes,
exactly as a user would by hand, so that what is tested is what is deployed. This module
owns their lifetimes: each child gets its own log file (the launcher's terminal stays
readable), a child that dies is noticed by ``poll()``, and ``stop()`` always ends every
child — politely (SIGINT, then SIGTERM) and then for good (SIGKILL) — also when the launcher
is interrupted. The rejected alternative, multiprocessing inside one Python process, would
share signal handling and crash together, which is exactly what a launcher must not do.
"""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import time
from collections.abc import Collection, Sequence
from dataclasses import dataclass, field
from pathlib import Path


class ChildDied(RuntimeError):
    """A child process of the group exited while the group was running."""

    def __init__(self, name: str, returncode: int, log_path: Path):
        tail = _tail(log_path)
        super().__init__(f"{name} exited with code {returncode}; last lines of {log_path}:\n{tail}")
        self.name = name
        self.returncode = returncode
        self.log_path = log_path


@dataclass
class Child:
    """One started program: its name, its process and where its output goes."""

    name: str
    argv: list[str]
    process: subprocess.Popen
    log_path: Path
    expected_exit: bool = False  # a child that is meant to finish (e.g. a companion after 'done')
    attached: bool = False  # shares the launcher's terminal and process group


@dataclass
class ProcessGroup:
    """The processes of one mission; a context manager that stops them all on exit."""

    log_dir: Path
    env: dict[str, str] | None = None
    children: list[Child] = field(default_factory=list)

    def __enter__(self) -> ProcessGroup:
        self.log_dir.mkdir(parents=True, exist_ok=True)
        return self

    def __exit__(self, *exc) -> None:
        self.stop()

    def start(
        self, name: str, argv: Sequence[str], expected_exit: bool = False, attached: bool = False
    ) -> Child:
        """Start ``argv`` with output to ``log_dir/name.log``; its own session, so signals are ours to send.

        ``attached`` children (a text ground station) keep the terminal instead: stdin, stdout and
        stderr stay the launcher's (Textual draws on stderr), the log stays empty, and they stay in
        the launcher's process group (a background group reading the terminal would be stopped by
        SIGTTIN); they are signalled by pid.
        """
        log_path = self.log_dir / f"{name}.log"
        env = {**os.environ, **(self.env or {})}
        with log_path.open("wb") as log:
            if attached:
                process = subprocess.Popen(list(argv), env=env)
            else:
                process = subprocess.Popen(
                    list(argv), stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, env=env,
                    start_new_session=True,
                )
        child = Child(name, list(argv), process, log_path, expected_exit, attached)
        self.children.append(child)
        return child

    def poll(self, ignore: Collection[str] = ()) -> None:
        """Raise ``ChildDied`` for the first child not in ``ignore`` that exited unexpectedly (or failed)."""
        for child in self.children:
            code = child.process.poll()
            if code is None or child.name in ignore:
                continue
            if code != 0 or not child.expected_exit:
                raise ChildDied(child.name, code, child.log_path)

    def running(self, name: str) -> bool:
        return any(c.name == name and c.process.poll() is None for c in self.children)

    def stop(self, grace_s: float = 5.0) -> dict[str, int]:
        """End every child: SIGINT, then SIGTERM, then SIGKILL; returns their exit codes."""
        for sig, wait_s in ((signal.SIGINT, grace_s), (signal.SIGTERM, grace_s), (signal.SIGKILL, grace_s)):
            alive = [c for c in self.children if c.process.poll() is None]
            if not alive:
                break
            for child in alive:
                _signal(child, sig)
            deadline = time.monotonic() + wait_s
            while time.monotonic() < deadline and any(c.process.poll() is None for c in alive):
                time.sleep(0.05)
        return {c.name: c.process.poll() for c in self.children}


def _signal(child: Child, sig: int) -> None:
    """Signal the child's whole process group (its own children too), or only it when attached."""
    with contextlib.suppress(ProcessLookupError):
        if child.attached:
            child.process.send_signal(sig)
        else:
            os.killpg(child.process.pid, sig)


def _tail(path: Path, lines: int = 15) -> str:
    try:
        return "\n".join(path.read_text(errors="replace").splitlines()[-lines:])
    except OSError:
        return "(no log)"
