"""Runs on rigs with several actuators or limbs: their columns, and their samples as blocks.

Revision ID: 0004
Revises: 0003
"""

import sqlalchemy as sa
from alembic import op

revision = "0004"
down_revision = "0003"
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.add_column("runs", sa.Column("columns", sa.JSON, nullable=True))
    op.create_table(
        "sample_blocks",
        sa.Column("run_id", sa.Integer, sa.ForeignKey("runs.id", ondelete="CASCADE"), primary_key=True),
        sa.Column("first_idx", sa.BigInteger, primary_key=True),
        sa.Column("n_rows", sa.Integer, nullable=False),
        sa.Column("data", sa.LargeBinary, nullable=False),
    )


def downgrade() -> None:
    op.drop_table("sample_blocks")
    with op.batch_alter_table("runs") as batch:
        batch.drop_column("columns")
