"""The lease holder identity of a deployment's coordinator (`server.coordinator.identity`):
a restarted process may take over the leases of its ended predecessors, and a second live
process of the same deployment never gets that right."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

from server.coordinator.identity import claim_identity
from tests.serving import REPO

HOLD = """
import sys, time
from pathlib import Path
from server.coordinator.identity import claim_identity
identity = claim_identity(Path(sys.argv[1]))
print(identity.owner, identity.holds_lock, flush=True)
time.sleep(600)
"""


def _holder(data_dir: Path) -> tuple[subprocess.Popen[str], str]:
    """Another live process of the deployment, holding its lock; its lease holder name."""
    proc = subprocess.Popen(
        [sys.executable, "-c", HOLD, str(data_dir)],
        cwd=REPO,
        env=os.environ | {"PYTHONPATH": str(REPO)},
        stdout=subprocess.PIPE,
        text=True,
    )
    assert proc.stdout is not None
    owner, holds = proc.stdout.readline().split()
    assert holds == "True"
    return proc, owner


def test_a_restarted_process_may_take_over_the_leases_of_its_ended_predecessor(
    tmp_path: Path,
) -> None:
    first = claim_identity(tmp_path)
    assert first.holds_lock and first.predecessors == ()
    first.release()
    second = claim_identity(tmp_path)
    try:
        assert second.holds_lock
        assert second.predecessors == (first.owner,)
        assert second.owner != first.owner  # a name of its own, never shared
    finally:
        second.release()


def test_a_sigkilled_holder_frees_the_lock_for_its_successor(tmp_path: Path) -> None:
    proc, dead = _holder(tmp_path)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    successor = claim_identity(tmp_path)
    try:
        assert successor.holds_lock
        assert dead in successor.predecessors
    finally:
        successor.release()


def test_a_second_live_process_of_the_deployment_takes_over_nothing(tmp_path: Path) -> None:
    proc, live = _holder(tmp_path)
    try:
        second = claim_identity(tmp_path)
        assert not second.holds_lock
        assert second.predecessors == ()  # the live holder's leases stay its own
        assert second.owner != live
    finally:
        proc.kill()
        proc.wait()


def test_a_second_coordinator_in_the_same_process_takes_over_nothing(tmp_path: Path) -> None:
    # POSIX locks belong to the process: a second claim in it must not read the first's
    # name as a predecessor (nor close the first's descriptor, which would free the lock).
    first = claim_identity(tmp_path)
    try:
        second = claim_identity(tmp_path)
        assert not second.holds_lock and second.predecessors == ()
        proc = subprocess.Popen(
            [sys.executable, "-c", HOLD, str(tmp_path)],
            cwd=REPO,
            env=os.environ | {"PYTHONPATH": str(REPO)},
            stdout=subprocess.PIPE,
            text=True,
        )
        try:
            assert proc.stdout is not None
            _, holds = proc.stdout.readline().split()
            assert holds == "False", "the first claim lost its lock"
        finally:
            proc.kill()
            proc.wait()
    finally:
        first.release()


def test_names_from_another_host_are_never_taken_over(tmp_path: Path) -> None:
    (tmp_path / "coordinator.lock").write_text('["elsewhere:12:abcd1234"]')
    identity = claim_identity(tmp_path)
    try:
        assert identity.holds_lock and identity.predecessors == ()
    finally:
        identity.release()
