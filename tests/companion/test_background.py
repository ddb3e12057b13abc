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
    async def main():
        worker = []
        ok = in_daemon_thread(lambda a, b: (worker.append(threading.current_thread()), a + b)[1], 2, 3)
        assert await ok == 5
        assert worker[0] is not threading.main_thread() and worker[0].daemon
        with pytest.raises(ValueError, match="bad kernel"):
            await in_daemon_thread(lambda: (_ for _ in ()).throw(ValueError("bad kernel")))

    asyncio.run(main())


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
