"""The web API: app factory, thin routes, the WebSocket stream."""

from .app import create_app

__all__ = ["create_app"]
