"""Start-up work in a daemon thread, awaited later from the event loop.

``asyncio.to_thread`` runs its call in the loop's default executor, whose threads the interpreter
joins at exit: a companion whose vehicle never answers would exit only once the call was over
(numba compiling the decision's kernels on a cold cache takes seconds), not at its connect
timeout. A daemon thread is not waited for.
"""

from __future__ import annotations

import asyncio
import contextlib
import threading
from collections.abc import Callable
from typing import TypeVar

T = TypeVar("T")


def in_daemon_thread(work: Callable[..., T], *args: object, name: str = "start-up") -> asyncio.Future[T]:
    """Run ``work(*args)`` in a daemon thread now; the returned future of the running loop gets its
    result or its exception. A loop that has closed meanwhile (the companion gave up) gets nothing."""
    loop = asyncio.get_running_loop()
    future: asyncio.Future[T] = loop.create_future()

    def settle(result: object, error: BaseException | None) -> None:
        if future.cancelled():
            return
        if error is None:
            future.set_result(result)
        else:
            future.set_exception(error)

    def run() -> None:
        try:
            result, error = work(*args), None
        except Exception as caught:  # handed to the awaiting task, which raises it
            result, error = None, caught
        with contextlib.suppress(RuntimeError):  # the loop closed: nobody awaits it any more
            loop.call_soon_threadsafe(settle, result, error)

    threading.Thread(target=run, name=name, daemon=True).start()
    return future
