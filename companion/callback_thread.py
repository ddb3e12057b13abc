"""Give MAVSDK's callback thread one Python thread state for its lifetime.

MAVSDK calls every subscription's callback from a C++ thread of its own, through a ctypes
callback. A thread that Python did not start has no thread state, so for each call ctypes'
``PyGILState_Ensure`` makes one and its ``PyGILState_Release`` deletes it again. On Python 3.11 a
new thread state also maps its first frame stack chunk and the deletion unmaps it, and an
``munmap`` in a process whose threads run on both cores interrupts the other core to flush its
TLB. With 20 direct messages and a few telemetry updates a sim second, at 10×, that was 250
thread states a wall second per companion; ``perf record`` put MAVSDK's callback thread at about
a tenth of a companion's CPU, half of it in the kernel (page-table updates, TLB-flush IPIs).

:func:`keep_thread_state` takes one extra ``PyGILState_Ensure`` on the calling thread and never
releases it. The nesting count then stays above zero between callbacks, so ctypes' own
Ensure/Release pairs find the thread's state and keep it; the GIL is still released after every
callback. Call it from inside a callback; it does its work once per thread. The rejected
alternative, turning the subscriptions into polling from a Python thread, would add latency and
a wake-up of its own per message.
"""

from __future__ import annotations

import ctypes
import threading

_kept: set[int] = set()  # native ids of the threads that hold their state
_lock = threading.Lock()


def keep_thread_state() -> None:
    """Keep the calling thread's Python thread state alive from now on (once per thread)."""
    ident = threading.get_native_id()
    if ident in _kept:
        return
    with _lock:
        if ident not in _kept:
            ctypes.pythonapi.PyGILState_Ensure()  # the GIL is held here: this only counts one more holder
            _kept.add(ident)
