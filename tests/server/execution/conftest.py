from tests.worker.support import module_redis_sandbox, redis_sandbox  # noqa: F401
