"""Schema migrations (Alembic): every Storage brings its database to the latest revision at start.

A database made before migrations existed (its tables created directly, no ``alembic_version``)
is recognised as revision 0001 and upgraded in place. On PostgreSQL an advisory lock keeps two
servers starting together from migrating the same database at once.
"""

from __future__ import annotations

from pathlib import Path

from alembic import command
from alembic.config import Config
from alembic.runtime.migration import MigrationContext
from alembic.script import ScriptDirectory
from sqlalchemy import inspect, text
from sqlalchemy.engine import Engine

SCRIPTS = Path(__file__).parent / "migrations"
LOCK_KEY = 0x5AA5E115E          # pg_advisory_xact_lock key for smasense's migrations


def _config(connection) -> Config:
    cfg = Config()
    cfg.set_main_option("script_location", str(SCRIPTS))
    cfg.attributes["connection"] = connection
    return cfg


def head_revision() -> str:
    head = ScriptDirectory(str(SCRIPTS)).get_current_head()
    if head is None:
        raise RuntimeError(f"no migration in {SCRIPTS}")
    return head


def current_revision(engine: Engine) -> str | None:
    with engine.connect() as conn:
        return MigrationContext.configure(conn).get_current_revision()


def upgrade(engine: Engine) -> str:
    """Bring the database to the head revision; returns it."""
    with engine.begin() as conn:
        if conn.dialect.name == "postgresql":
            conn.execute(text("SELECT pg_advisory_xact_lock(:k)"), {"k": LOCK_KEY})
        cfg = _config(conn)
        tables = set(inspect(conn).get_table_names())
        if "runs" in tables and "alembic_version" not in tables:
            command.stamp(cfg, "0001")          # made by create_all before migrations: that is 0001
        if MigrationContext.configure(conn).get_current_revision() != head_revision():
            command.upgrade(cfg, "head")
    return head_revision()
