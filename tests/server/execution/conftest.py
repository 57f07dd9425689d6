import pytest

from server.execution.rq_executor import RQExecutor
from tests.worker.support import RedisSandbox, module_redis_sandbox, redis_sandbox  # noqa: F401


@pytest.fixture
def executor(redis_sandbox: RedisSandbox) -> RQExecutor:  # noqa: F811
    """An RQ executor on the test's private queue and results key."""
    return RQExecutor(
        redis_sandbox.url, queue=redis_sandbox.queue, results_key=redis_sandbox.results_key
    )
