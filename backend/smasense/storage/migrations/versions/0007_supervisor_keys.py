"""A one-coil rig's supervisor under its actuator's key, as every supervisor is kept per actuator: ``<rig_id>``
becomes ``<rig_id>/coil`` (the one-coil layout's actuator). Where a rig stored both, the per-actuator row is the
one its start-up restored, and the other goes. A key that would not fit the column's 64 characters could never
be restored and is left as it was.

Revision ID: 0007
Revises: 0006
"""

import sqlalchemy as sa
from alembic import op

revision = "0007"
down_revision = "0006"
branch_labels = None
depends_on = None

BARE = "rig_id NOT LIKE :slash"            # a key naming no actuator


def upgrade() -> None:
    op.execute(sa.text(f"DELETE FROM supervisors WHERE {BARE} AND rig_id || '/coil' IN "
                       "(SELECT rig_id FROM supervisors)").bindparams(slash="%/%"))
    op.execute(sa.text(f"UPDATE supervisors SET rig_id = rig_id || '/coil' WHERE {BARE} AND length(rig_id) <= 59")
               .bindparams(slash="%/%"))


def downgrade() -> None:
    """Nothing to undo: revision 0006's start-up read the per-actuator key before the rig's own."""
