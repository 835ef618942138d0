"""Table definitions. Samples are one row per control tick, columns as the sample contract."""

from __future__ import annotations

from datetime import datetime

from sqlalchemy import (
    JSON,
    BigInteger,
    Column,
    Float,
    ForeignKey,
    Index,
    Integer,
    LargeBinary,
    String,
    Table,
    Text,
)
from sqlalchemy.orm import DeclarativeBase, Mapped, mapped_column

from smasense.columns import COLUMNS


class Base(DeclarativeBase):
    pass


class RunRow(Base):
    __tablename__ = "runs"

    id: Mapped[int] = mapped_column(Integer, primary_key=True, autoincrement=True)
    kind: Mapped[str] = mapped_column(String(32))
    status: Mapped[str] = mapped_column(String(16), index=True)
    created_at: Mapped[datetime]
    started_at: Mapped[datetime | None]
    ended_at: Mapped[datetime | None]
    params: Mapped[dict] = mapped_column(JSON, default=dict)
    rig: Mapped[dict] = mapped_column(JSON, default=dict)
    thermal_model: Mapped[dict | None] = mapped_column(JSON, nullable=True)
    estimator: Mapped[dict | None] = mapped_column(JSON, nullable=True)
    units: Mapped[dict | None] = mapped_column(JSON, nullable=True)
    n_samples: Mapped[int] = mapped_column(BigInteger, default=0)
    end_reason: Mapped[str | None] = mapped_column(Text, nullable=True)
    session_id: Mapped[str | None] = mapped_column(String(64), nullable=True)
    rig_id: Mapped[str] = mapped_column(String(64), default="default", index=True)   # which rig, in a shared database
    # the sample columns of a run on a rig with several actuators or limbs (its samples are in
    # sample_blocks); None: the one-coil contract, one row per tick in the samples table
    columns: Mapped[list | None] = mapped_column(JSON, nullable=True)
    # what the run measured of itself when it ended: tracking error per angle source, the reflex's firings
    summary: Mapped[dict | None] = mapped_column(JSON, nullable=True)


class ThermalModelRow(Base):
    __tablename__ = "thermal_models"

    id: Mapped[int] = mapped_column(Integer, primary_key=True, autoincrement=True)
    created_at: Mapped[datetime]
    a1: Mapped[float] = mapped_column(Float)
    a2: Mapped[float] = mapped_column(Float)
    a3: Mapped[float] = mapped_column(Float)
    dt_s: Mapped[float] = mapped_column(Float)
    rmse_C: Mapped[float] = mapped_column(Float)
    n_pairs: Mapped[int] = mapped_column(Integer)
    run_ids: Mapped[list] = mapped_column(JSON)
    u_unit: Mapped[str] = mapped_column(String(16), default="V")
    input: Mapped[str] = mapped_column(String(8), default="V", server_default="V")   # "V" or "P"
    extra: Mapped[dict] = mapped_column(JSON, default=dict)   # residual stats, fit preview for the page


class SupervisorRow(Base):
    """A rig's active supervisor: which thermal model, at which T_max and gamma (one row per rig)."""

    __tablename__ = "supervisors"

    rig_id: Mapped[str] = mapped_column(String(64), primary_key=True)
    thermal_model_id: Mapped[int] = mapped_column(Integer, ForeignKey("thermal_models.id", ondelete="CASCADE"))
    T_max: Mapped[float] = mapped_column(Float)
    gamma: Mapped[float] = mapped_column(Float)
    lead_s: Mapped[float] = mapped_column(Float, default=0.0, server_default="0")
    guard: Mapped[str] = mapped_column(String(16), default="thermocouple", server_default="thermocouple")
    activated_at: Mapped[datetime]


class AnnotationRow(Base):
    """A note or an automatic marker on a run, at run time ``t`` (s), optionally over ``[t, t_end]``."""

    __tablename__ = "annotations"

    id: Mapped[int] = mapped_column(Integer, primary_key=True, autoincrement=True)
    run_id: Mapped[int] = mapped_column(Integer, ForeignKey("runs.id", ondelete="CASCADE"), index=True)
    t: Mapped[float] = mapped_column(Float)
    t_end: Mapped[float | None] = mapped_column(Float, nullable=True)
    kind: Mapped[str] = mapped_column(String(16))
    text: Mapped[str] = mapped_column(Text)
    created_at: Mapped[datetime]


class ModelRow(Base):
    __tablename__ = "models"

    id: Mapped[int] = mapped_column(Integer, primary_key=True, autoincrement=True)
    created_at: Mapped[datetime]
    kind: Mapped[str] = mapped_column(String(32), index=True)
    document: Mapped[dict] = mapped_column(JSON)           # the smasense-model/1 file
    active: Mapped[bool] = mapped_column(default=False)
    extra: Mapped[dict] = mapped_column(JSON, default=dict)  # previews and curves for the page


# SQL identifiers are case-insensitive, so "t" and "T" need distinct column names in the database.
DB_COLUMN: dict[str, str] = {c: {"t": "t_s", "T": "temp_c"}.get(c, c) for c in COLUMNS}

SAMPLE_TABLE = Table(
    "samples",
    Base.metadata,
    Column("run_id", Integer, ForeignKey("runs.id", ondelete="CASCADE"), primary_key=True),
    Column("idx", BigInteger, primary_key=True),
    *(Column(DB_COLUMN[name], Float, nullable=True, key=name) for name in COLUMNS),
)

# Samples of a run with a layout of its own (several actuators or limbs): consecutive ticks as one
# block, float64, row-major (n_rows x the run's columns), NaN where a value is missing. Any layout
# fits without a migration; a column is read by decoding the run's blocks (docs/architecture.md).
BLOCK_TABLE = Table(
    "sample_blocks",
    Base.metadata,
    Column("run_id", Integer, ForeignKey("runs.id", ondelete="CASCADE"), primary_key=True),
    Column("first_idx", BigInteger, primary_key=True),
    Column("n_rows", Integer, nullable=False),
    Column("data", LargeBinary, nullable=False),
)

Index("ix_runs_created", RunRow.created_at)
