"""Proprioception: the pose model's estimate and the bend sensor in the one-coil samples table, and a
run's summary (its tracking error against the camera's truth, and the reflex's firings).

Revision ID: 0005
Revises: 0004
"""

import sqlalchemy as sa
from alembic import op

revision = "0005"
down_revision = "0004"
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.add_column("samples", sa.Column("theta_hat", sa.Float, nullable=True))
    op.add_column("samples", sa.Column("bend", sa.Float, nullable=True))
    op.add_column("runs", sa.Column("summary", sa.JSON, nullable=True))


def downgrade() -> None:
    with op.batch_alter_table("runs") as batch:
        batch.drop_column("summary")
    with op.batch_alter_table("samples") as batch:
        batch.drop_column("bend")
        batch.drop_column("theta_hat")
