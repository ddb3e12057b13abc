"""Sessions opened from ``ZenohSettings`` run Zenoh's receive runtime on one thread, unless the user says."""

from __future__ import annotations

import os
import subprocess
import sys

from companion.zenoh_config import RUNTIME_ENV

THREADS_OF_A_LINK = """
import os, socket, time, zenoh
from companion import zenoh_config
from groundstation.ports import free_port
endpoint = f"tcp/127.0.0.1:{free_port(socket.SOCK_STREAM)}"
router = zenoh.open(zenoh_config.router((endpoint,)).to_config())
client = zenoh.open(zenoh_config.client(endpoint).to_config())
time.sleep(0.5)  # the link is up and its receive tasks are running
tasks = os.listdir("/proc/self/task")
print(" ".join(sorted(open(f"/proc/self/task/{t}/comm").read().strip() for t in tasks)))
client.close(); router.close()
"""


def thread_names(env: dict[str, str]) -> list[str]:
    out = subprocess.run([sys.executable, "-c", THREADS_OF_A_LINK], capture_output=True, text=True,
                         check=True, timeout=60, env=env)
    return out.stdout.split()


def test_one_receive_thread_by_default_and_the_users_runtime_setting_wins():
    env = {k: v for k, v in os.environ.items() if k != RUNTIME_ENV}
    ours = thread_names(env)
    assert "rx-0" in ours and "rx-1" not in ours, ours
    theirs = thread_names({**env, RUNTIME_ENV: "(rx: (worker_threads: 2))"})
    assert "rx-0" in theirs and "rx-1" in theirs, theirs
