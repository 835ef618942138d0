"""Rig layouts and the column names they give (docs/contracts.md, "Rigs with several actuators")."""

import pytest

from smasense.columns import COLUMNS
from smasense.layout import BUILT_IN, ONE_COIL, Actuator, Layout, LayoutError, Limb, pair, split_column, two_limbs


def test_a_one_coil_rig_keeps_every_bare_column():
    assert ONE_COIL.single and ONE_COIL.columns() == COLUMNS
    assert ONE_COIL.column("T") == "T" and ONE_COIL.column("theta", "limb") == "theta"


def test_the_pair_names_its_coils_and_keeps_the_one_limb_bare():
    cols = pair().columns()
    assert cols[:5] == ("t", "u_nom.fwd", "u_nom.rev", "u.fwd", "u.rev")
    for c in ("T.fwd", "T.rev", "R.fwd", "R.rev", "F_sma_hat.rev", "theta", "F_ext", "contact"):
        assert c in cols
    assert "T" not in cols and "theta.limb" not in cols
    assert pair().units()["T.rev"] == "degC" and pair().units()["i.fwd"] == "A"


def test_the_two_limb_rig_names_coils_and_limbs():
    layout = two_limbs()
    cols = layout.columns()
    assert len(cols) == 1 + 9 * 4 + 8 * 2      # limbs: theta_hat and bend among them; coils: T_wire_hat, T_wire
    assert {"T.limb0_fwd", "T.limb1_rev", "theta.limb0", "theta.limb1", "F_ext.limb1", "contact.limb0"} <= set(cols)
    assert [a["side"] for a in layout.public()["actuators"]] == [1, -1, 1, -1]
    assert layout.public()["limbs"][1] == {"name": "limb1", "actuators": ["limb1_fwd", "limb1_rev"], "angle": "camera"}
    assert split_column("T.limb0_fwd") == ("T", "limb0_fwd") and split_column("theta") == ("theta", None)
    assert Layout.from_public(layout.public()) == layout
    assert set(BUILT_IN) == {"sim", "sim:pair", "sim:two-limbs"}


@pytest.mark.parametrize("actuators,limbs,says", [
    ((Actuator("a", "l"), Actuator("a", "l")), (Limb("l", ("a", "a")),), "distinct"),
    ((Actuator("a", "nowhere"),), (Limb("l", ()),), "no limb"),
    ((Actuator("a", "l", side=0),), (Limb("l", ("a",)),), "side"),
    ((Actuator("a.b", "l"),), (Limb("l", ("a.b",)),), "a name is"),
    ((Actuator("a", "l"), Actuator("b", "l")), (Limb("l", ("a",)),), "lists"),
    ((), (Limb("l", ()),), "at least one"),
])
def test_a_layout_that_cannot_be_is_refused_with_its_reason(actuators, limbs, says):
    with pytest.raises(LayoutError, match=says):
        Layout(actuators, limbs)


def test_a_column_names_an_owner_the_layout_has():
    with pytest.raises(LayoutError, match="needs one of the actuators"):
        pair().column("T")
    with pytest.raises(LayoutError, match="not this layout"):
        ONE_COIL.column("T", "fwd")
    with pytest.raises(LayoutError, match="not a layout document"):
        Layout.from_public({"actuators": [{"limb": "l"}], "limbs": []})


def test_the_rig_state_and_every_run_record_carry_the_layout(tmp_path):
    from fastapi.testclient import TestClient

    from smasense.api.app import create_app
    from smasense.config import Settings

    with TestClient(create_app(Settings(db_url=f"sqlite:///{tmp_path / 'x.db'}", rate_hz=20.0))) as c:
        state = c.get("/api/rig").json()
        assert state["layout"] == ONE_COIL.public() == state["rig"]["layout"]
        assert state["layout"]["actuators"] == [{"name": "coil", "limb": "limb", "side": 1}]
        assert state["columns"] == list(COLUMNS) and state["units"]["T"] == "degC"
        run = c.post("/api/runs", json={"kind": "manual"}).json()
        assert run["rig"]["layout"] == ONE_COIL.public() and run["columns"] == list(COLUMNS)
        c.post(f"/api/runs/{run['id']}/stop")
