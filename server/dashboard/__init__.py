"""The browser dashboard: plain ES modules and CSS served by the API app, no build step.

:func:`install_dashboard` mounts it: ``/`` is the page, ``/dashboard/*`` its static files.
Everything it shows comes from the public REST API, in the browser, with the token the user
types in (kept in ``localStorage``).
"""

from server.dashboard.routes import STATIC_DIR, install_dashboard

__all__ = ["STATIC_DIR", "install_dashboard"]
