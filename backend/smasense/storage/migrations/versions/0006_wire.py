"""The wire's temperature: the two-node model's estimate and the simulator's truth in the one-coil samples
table, and which temperature an active supervisor guards.

Revision ID: 0006
Revises: 0005
"""

import sqlalchemy as sa
from alembic import op

revision = "0006"
down_revision = "0005"
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.add_column("samples", sa.Column("T_wire_hat", sa.Float, nullable=True))
    op.add_column("samples", sa.Column("T_wire", sa.Float, nullable=True))
    op.add_column("supervisors", sa.Column("guard", sa.String(16), nullable=False, server_default="thermocouple"))


def downgrade() -> None:
    with op.batch_alter_table("supervisors") as batch:
        batch.drop_column("guard")
    with op.batch_alter_table("samples") as batch:
        batch.drop_column("T_wire")
        batch.drop_column("T_wire_hat")
