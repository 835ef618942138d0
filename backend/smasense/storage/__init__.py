"""Storage: SQLAlchemy tables and queries for runs and samples (SQLite by default, PostgreSQL by URL)."""

from .db import Storage, RunNotFound

__all__ = ["Storage", "RunNotFound"]
