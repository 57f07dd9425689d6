"""Refuse query parameters a route does not take, instead of silently ignoring them.

``GET /experiments?stauts=running`` would otherwise list every experiment, and the typo would
go unnoticed; it is a 422 that names the parameter and the closest one the route takes.
"""

from __future__ import annotations

import difflib

from fastapi import Request
from fastapi.dependencies.models import Dependant
from fastapi.routing import APIRoute

from server.errors import InvalidRequest


async def refuse_unknown_query_parameters(request: Request) -> None:
    """An app-wide dependency: 422 for a query parameter the matched route does not declare
    (``async``: it only reads the route, so it runs on the event loop, not in a thread)."""
    route = request.scope.get("route")
    if not isinstance(route, APIRoute):
        return
    known = _query_names(route.dependant)
    for name in request.query_params:
        if name in known:
            continue
        close = difflib.get_close_matches(name, sorted(known), n=1)
        hint = f"did you mean {close[0]!r}? " if close else ""
        takes = ", ".join(sorted(known)) or "none"
        raise InvalidRequest(
            f"unknown query parameter {name!r}; {hint}this route takes: {takes}",
            field=name or None,
            fix=f"{hint}remove or correct it; see /docs for each route's parameters",
        )


def _query_names(dependant: Dependant) -> set[str]:
    names = {param.alias for param in dependant.query_params}
    for sub in dependant.dependencies:
        names |= _query_names(sub)
    return names
