"""Start-up work in a daemon thread: its result or error reaches the loop; nobody waits for it at exit."""

from __future__ import annotations

import asyncio
import subprocess
import sys
import threading
import time

import pytest

from companion.background import in_daemon_thread


def test_the_result_and_the_error_reach_the_awaiting_task():
    workers = []

    def add(a: int, b: int) -> int:
        workers.append(threading.current_thread())
        return a + b

    def broken() -> None:
        raise ValueError("bad kernel")

    async def main():
        assert await in_daemon_thread(add, 2, 3) == 5
        with pytest.raises(ValueError, match="bad kernel"):
            await in_daemon_thread(broken)

    asyncio.run(main())
    assert workers[0] is not threading.main_thread() and workers[0].daemon


def test_a_process_that_gives_up_exits_without_waiting_for_the_work():
    """As a companion whose vehicle never answers: it exits at its timeout, not after a slow compile."""
    script = (
        "import asyncio, time\n"
        "from companion.background import in_daemon_thread\n"
        "async def main():\n"
        "    in_daemon_thread(time.sleep, 30)\n"
        "    await asyncio.sleep(0.2)\n"
        "    raise SystemExit(4)\n"
        "asyncio.run(main())\n"
    )
    started_s = time.monotonic()
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=20)
    assert done.returncode == 4 and done.stderr == ""
    assert time.monotonic() - started_s < 10
