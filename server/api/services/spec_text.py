"""Checking a spec sent as YAML or JSON text (``POST /experiments/validate``).

The text is read by :mod:`server.specs` (the loader the CLI uses too: safe YAML without
aliases, bounded nesting, finite numbers, the spec model), then checked against the server's
limits exactly as ``POST /experiments`` checks its body. Nothing is stored.
"""

from __future__ import annotations

from server.api.schemas import SpecCheckOut
from server.api.services.experiments import check_server_limits
from server.errors import InvalidRequest
from server.settings import Settings
from server.specs import SpecError, estimate_compute, load_spec_text


def check_spec_text(body: bytes, settings: Settings) -> SpecCheckOut:
    """Validate a spec text as ``POST /experiments`` would; the spec with defaults filled in."""
    try:
        spec = load_spec_text(body, "the body").spec
    except SpecError as exc:
        raise InvalidRequest(exc.items[0].message, items=exc.items) from None
    check_server_limits(spec, settings)
    estimate = estimate_compute(spec, settings.robot_steps_per_core_s)
    return SpecCheckOut(
        spec=spec.model_dump(mode="json"),
        robot_steps=estimate.robot_steps,
        cpu_core_hours=estimate.cpu_core_hours,
        robot_steps_per_core_s=estimate.robot_steps_per_core_s,
    )
