"""Specs as people write them: reading YAML/JSON, the words for what is wrong, what it costs.

Below both the CLI and the API: ``umevo run``/``demo``/``submit`` and ``POST /experiments``
(``/validate``) read, refuse and estimate specs with this one package.
"""

from server.specs.estimate import ComputeEstimate, describe_estimate, estimate_compute
from server.specs.load import (
    LoadedSpec,
    SpecError,
    load_spec_file,
    load_spec_text,
    read_spec_file,
)
from server.specs.problems import ErrorItem, describe_validation_errors

__all__ = [
    "ComputeEstimate",
    "ErrorItem",
    "LoadedSpec",
    "SpecError",
    "describe_estimate",
    "describe_validation_errors",
    "estimate_compute",
    "load_spec_file",
    "load_spec_text",
    "read_spec_file",
]
