"""`server.execution.batch`: the batch computation both executors run."""

from __future__ import annotations

import json

from server.execution import batch
from server.execution.messages import BatchResult
from server.execution.validate import validate_result
from tests.worker.support import chromosomes, make_job, tiny_spec


def test_the_result_dict_is_exactly_the_batch_result_models_dump() -> None:
    spec = tiny_spec()
    job = make_job(spec, chromosomes(spec, 3), first_index=5)
    message = batch.run_job(job.to_json_dict(), "host:1")

    parsed = BatchResult.model_validate(message, strict=True)
    assert parsed.model_dump(mode="json", exclude_none=True) == message
    dumped = parsed.model_dump(mode="json", exclude_none=True)
    assert json.dumps(dumped) == json.dumps(message)  # same key order
    assert validate_result(job, json.dumps(message)) == parsed
    assert "results" not in message  # the individuals travel as arrays
    assert [parsed.individual(k).index for k in range(parsed.rows)] == [5, 6, 7]
