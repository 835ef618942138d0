"""Storage: SQLAlchemy tables and queries for runs and samples (SQLite by default, PostgreSQL by URL)."""

from .db import ModelNotFound, RunNotFound, Storage

__all__ = ["ModelNotFound", "RunNotFound", "Storage"]
