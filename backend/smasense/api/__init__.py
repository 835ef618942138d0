"""The web API: app factory, thin routes, the WebSocket stream."""

from smasense.api.app import create_app

__all__ = ["create_app"]
