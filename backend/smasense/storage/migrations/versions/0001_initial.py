"""The first schema: runs, samples, thermal models, estimator models (the tables before migrations).

Revision ID: 0001
Revises:
"""

import sqlalchemy as sa
from alembic import op

revision = "0001"
down_revision = None
branch_labels = None
depends_on = None

# the sample columns as this revision made them, frozen here: a later column is a later revision's
# (t and T are t_s and temp_c in the database: SQL identifiers are case-insensitive)
SAMPLE_COLUMNS = ("t_s", "u_nom", "u", "V", "i", "R", "temp_c", "theta", "setpoint",
                  "F_ext", "F_sma", "F_sma_hat", "F_hat", "contact")


def upgrade() -> None:
    op.create_table(
        "runs",
        sa.Column("id", sa.Integer, primary_key=True, autoincrement=True),
        sa.Column("kind", sa.String(32), nullable=False),
        sa.Column("status", sa.String(16), nullable=False, index=True),
        sa.Column("created_at", sa.DateTime, nullable=False),
        sa.Column("started_at", sa.DateTime, nullable=True),
        sa.Column("ended_at", sa.DateTime, nullable=True),
        sa.Column("params", sa.JSON, nullable=False),
        sa.Column("rig", sa.JSON, nullable=False),
        sa.Column("thermal_model", sa.JSON, nullable=True),
        sa.Column("estimator", sa.JSON, nullable=True),
        sa.Column("units", sa.JSON, nullable=True),
        sa.Column("n_samples", sa.BigInteger, nullable=False),
        sa.Column("end_reason", sa.Text, nullable=True),
        sa.Column("session_id", sa.String(64), nullable=True),
        sa.Column("rig_id", sa.String(64), nullable=False, index=True),
    )
    op.create_index("ix_runs_created", "runs", ["created_at"])
    op.create_table(
        "thermal_models",
        sa.Column("id", sa.Integer, primary_key=True, autoincrement=True),
        sa.Column("created_at", sa.DateTime, nullable=False),
        sa.Column("a1", sa.Float, nullable=False),
        sa.Column("a2", sa.Float, nullable=False),
        sa.Column("a3", sa.Float, nullable=False),
        sa.Column("dt_s", sa.Float, nullable=False),
        sa.Column("rmse_C", sa.Float, nullable=False),
        sa.Column("n_pairs", sa.Integer, nullable=False),
        sa.Column("run_ids", sa.JSON, nullable=False),
        sa.Column("u_unit", sa.String(16), nullable=False),
        sa.Column("extra", sa.JSON, nullable=False),
    )
    op.create_table(
        "models",
        sa.Column("id", sa.Integer, primary_key=True, autoincrement=True),
        sa.Column("created_at", sa.DateTime, nullable=False),
        sa.Column("kind", sa.String(32), nullable=False, index=True),
        sa.Column("document", sa.JSON, nullable=False),
        sa.Column("active", sa.Boolean, nullable=False),
        sa.Column("extra", sa.JSON, nullable=False),
    )
    op.create_table(
        "samples",
        sa.Column("run_id", sa.Integer, sa.ForeignKey("runs.id", ondelete="CASCADE"), primary_key=True),
        sa.Column("idx", sa.BigInteger, primary_key=True),
        *(sa.Column(name, sa.Float, nullable=True) for name in SAMPLE_COLUMNS),
    )


def downgrade() -> None:
    for table in ("samples", "models", "thermal_models", "runs"):
        op.drop_table(table)
