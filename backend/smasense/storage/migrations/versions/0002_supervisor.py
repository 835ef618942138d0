"""Thermal models record their input (V or P); a rig's active supervisor is stored.

Revision ID: 0002
Revises: 0001
"""

import sqlalchemy as sa
from alembic import op

revision = "0002"
down_revision = "0001"
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.add_column("thermal_models", sa.Column("input", sa.String(8), nullable=False, server_default="V"))
    op.create_table(
        "supervisors",
        sa.Column("rig_id", sa.String(64), primary_key=True),
        sa.Column("thermal_model_id", sa.Integer, sa.ForeignKey("thermal_models.id", ondelete="CASCADE"),
                  nullable=False),
        sa.Column("T_max", sa.Float, nullable=False),
        sa.Column("gamma", sa.Float, nullable=False),
        sa.Column("lead_s", sa.Float, nullable=False, server_default="0"),
        sa.Column("activated_at", sa.DateTime, nullable=False),
    )


def downgrade() -> None:
    op.drop_table("supervisors")
    with op.batch_alter_table("thermal_models") as batch:
        batch.drop_column("input")
