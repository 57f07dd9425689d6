"""`umevo worker` on a Redis that does not answer tries again each second, one line each, and
gives up after UMEVO_WORKER_REDIS_GIVE_UP_S with one line naming the URL and the fix."""

from __future__ import annotations

import os
import subprocess
import sys

from tests.serving import REPO, free_port


def test_a_worker_gives_up_on_an_unreachable_redis_with_the_url_and_the_fix() -> None:
    url = f"redis://:secret@127.0.0.1:{free_port()}/0"  # nothing listens there
    env = dict(os.environ) | {
        "UMEVO_REDIS_URL": url,
        "UMEVO_WORKER_REDIS_GIVE_UP_S": "2",
        "PYTHONPATH": str(REPO),
    }
    worker = subprocess.run(
        [sys.executable, "-m", "server.cli.main", "worker"],
        cwd=REPO,
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert worker.returncode == 69
    lines = worker.stderr.strip().splitlines()
    shown = url.replace(":secret@", ":***@")
    assert "secret" not in worker.stderr
    assert lines[-1].startswith(f"umevo: giving up: Redis at {shown} has not answered for ")
    assert "(UMEVO_WORKER_REDIS_GIVE_UP_S=2)" in lines[-1]
    assert lines[-1].endswith(
        "Start redis-server there or correct UMEVO_REDIS_URL (or --redis-url), then start the "
        "worker again"
    )
    retries = [line for line in lines if "does not answer" in line]
    assert len(retries) >= 2 and all("trying again in 1.0 s" in line for line in retries)
    assert "Traceback" not in worker.stderr
