"""Storage: SQLAlchemy tables and queries for runs and samples (SQLite by default, PostgreSQL by URL)."""

from smasense.errors import ModelNotFound, RunNotFound
from smasense.storage.db import Storage
from smasense.storage.samples import sample_table

__all__ = ["ModelNotFound", "RunNotFound", "Storage", "sample_table"]
