"""A profile of extreme numbers on every operation of the live OpenAPI document: each numeric field of
each request (body, run parameters by kind, query) gets huge, tiny, negative and non-integer values,
one field at a time, on an otherwise plausible request. Every answer is a 2xx or 4xx, never a 5xx,
and the control loop ticks on afterwards. (Schemathesis covers the rest: tests/integration/test_api_fuzz.py.)
The app runs in this process on the simulated rig."""

from __future__ import annotations

import copy

import pytest
from fastapi.testclient import TestClient

from smasense.api.app import create_app
from smasense.config import Settings
from tests.waiting import wait_for

EXTREMES = [1e308, -1e308, 5e-324, -5e-324, -1, 0, 0.5, 2**63, -(2**63), 2**200]


@pytest.fixture(scope="module")
def client(tmp_path_factory):
    db = tmp_path_factory.mktemp("extreme") / "x.db"
    with TestClient(create_app(Settings(db_url=f"sqlite:///{db}"))) as c:
        yield c


def deref(spec: dict, s: dict) -> dict:
    while isinstance(s, dict) and "$ref" in s:
        s = spec["components"]["schemas"][s["$ref"].split("/")[-1]]
    return s


def numeric(spec: dict, s: dict) -> bool:
    s = deref(spec, s)
    if s.get("type") in ("number", "integer"):
        return True
    return any(numeric(spec, x) for x in s.get("anyOf", []))


def plausible(spec: dict, s: dict):
    """A value of schema ``s`` that its constraints would take (the defaults where given)."""
    s = deref(spec, s)
    if "default" in s:
        return copy.deepcopy(s["default"])
    if "enum" in s:
        return s["enum"][0]
    if "anyOf" in s:
        rest = [x for x in s["anyOf"] if deref(spec, x).get("type") != "null"]
        return plausible(spec, rest[0]) if rest else None
    t = s.get("type")
    if t == "object":
        return {k: plausible(spec, v) for k, v in s.get("properties", {}).items() if k in s.get("required", [])}
    if t == "array":
        return [plausible(spec, s.get("items", {}))] if s.get("minItems") else []
    if t in ("number", "integer"):
        lo = s.get("minimum", s.get("exclusiveMinimum", 0))
        return max(1, lo + 1) if t == "integer" else lo + 0.5
    if t == "boolean":
        return False
    return "x"


def body_cases(spec: dict, schema: dict):
    """(label, body) with one numeric field of ``schema`` (or of a run kind's params) made extreme."""
    schema = deref(spec, schema)
    base = plausible(spec, schema)
    props = schema.get("properties", {})
    for name, p in props.items():
        if numeric(spec, p) or (
            deref(spec, p).get("type") == "array" and numeric(spec, deref(spec, p).get("items", {}))
        ):
            is_list = deref(spec, p).get("type") == "array"
            for x in EXTREMES:
                yield f"{name}={x!r}", {**base, name: [x] if is_list else x}
    by_kind = props.get("params", {}).get("x-params-by-kind") or {}
    for kind, ps in by_kind.items():
        for name, p in deref(spec, ps).get("properties", {}).items():
            if numeric(spec, p):
                for x in EXTREMES:
                    yield f"params[{kind}].{name}={x!r}", {**base, "kind": kind, "params": {name: x}}


def operations(spec: dict):
    for path, methods in spec["paths"].items():
        for method, op in methods.items():
            url = path.replace("{run_id}", "1").replace("{model_id}", "1").replace("{campaign_id}", "1")
            body = (op.get("requestBody") or {}).get("content", {}).get("application/json", {}).get("schema")
            if body is not None:
                for label, b in body_cases(spec, body):
                    yield f"{method.upper()} {path} {label}", method, url, b
            for q in op.get("parameters", []):
                if q.get("in") == "query" and numeric(spec, q.get("schema", {})):
                    for x in EXTREMES:
                        yield f"{method.upper()} {path} ?{q['name']}={x!r}", method, f"{url}?{q['name']}={x!r}", None


def test_extreme_numbers_never_break_the_server_or_the_loop(client):
    spec = client.get("/openapi.json").json()
    cases = list(operations(spec))
    assert len(cases) > 300, "every numeric field of every operation is exercised"
    failures = []
    for label, method, url, body in cases:
        if method == "post" and url == "/api/rig/stop":
            continue
        r = client.request(method.upper(), url, json=body) if body is not None else client.request(method.upper(), url)
        if r.status_code >= 500:
            failures.append(f"{label}: {r.status_code} {r.text[:200]}")
        if r.status_code == 201 and url == "/api/runs":
            client.post(f"/api/runs/{r.json()['id']}/stop")
    assert not failures, "\n".join(failures[:30])
    state = client.get("/api/rig").json()
    assert state["tick_errors"] == 0
    wait_for(lambda: client.get("/api/rig").json()["ticks"] > state["ticks"] + 5, "the loop to tick on")
