"""What FastAPI's generated OpenAPI schema does not say by itself, written once and added to it:

- links: which response feeds which request (a created run's id into GET/stop/samples, a run into
  a thermal fit, ...), so clients and the stateful fuzzer (tests/integration/test_api_fuzz.py)
  can follow a created resource into its uses;
- the error body every 4xx has (``{"detail": ..., "field"?: ...}``);
- the content types of the export routes (CSV, Parquet, C header, Python module);
- the schema of each run kind's ``params`` (``RunCreate.params`` is an object whose shape depends on
  ``kind``): ``x-params-by-kind`` on RunCreate and ``x-params`` on CampaignCreate name components
  that the page builds its forms from.
"""

from __future__ import annotations

from fastapi import FastAPI

# producer (method, path) -> the operations that take its "id" as their path parameter
LINKS: dict[tuple[str, str], tuple[str, list[tuple[str, str]]]] = {
    ("post", "/api/runs"): (
        "run_id",
        [
            ("get", "/api/runs/{run_id}"),
            ("post", "/api/runs/{run_id}/stop"),
            ("get", "/api/runs/{run_id}/samples"),
            ("get", "/api/runs/{run_id}/hysteresis"),
            ("get", "/api/runs/{run_id}/annotations"),
            ("post", "/api/runs/{run_id}/annotations"),
        ],
    ),
    ("post", "/api/datasets"): (
        "run_id",
        [
            ("get", "/api/runs/{run_id}"),
            ("get", "/api/runs/{run_id}/samples"),
            ("get", "/api/runs/{run_id}/hysteresis"),
        ],
    ),
    ("post", "/api/thermal-models"): (
        "model_id",
        [("get", "/api/thermal-models/{model_id}"), ("post", "/api/thermal-models/{model_id}/activate")],
    ),
    ("post", "/api/models"): (
        "model_id",
        [
            ("get", "/api/models/{model_id}"),
            ("post", "/api/models/{model_id}/activate"),
            ("post", "/api/models/{model_id}/threshold"),
            ("get", "/api/models/{model_id}/download"),
            ("get", "/api/models/{model_id}/surface"),
        ],
    ),
    ("post", "/api/campaigns"): (
        "campaign_id",
        [
            ("get", "/api/campaigns/{campaign_id}"),
            ("post", "/api/campaigns/{campaign_id}/confirm"),
            ("post", "/api/campaigns/{campaign_id}/stop"),
        ],
    ),
}


# producer -> (operation taking a list of its ids in the body, the body with "$id" for the new id)
BODY_LINKS: dict[tuple[str, str], list[tuple[str, str, dict]]] = {
    ("post", "/api/runs"): [("post", "/api/thermal-models", {"run_ids": ["$id"]}),
                            ("post", "/api/models", {"kind": "no_contact", "run_ids": ["$id"]}),
                            ("post", "/api/analysis/operating-limit", {"run_ids": ["$id"]})],
    ("post", "/api/datasets"): [("post", "/api/thermal-models", {"run_ids": ["$id"]}),
                                ("post", "/api/models", {"kind": "contact_force", "run_ids": ["$id"]})],
}

CONTENT_TYPES: dict[tuple[str, str], list[str]] = {
    ("get", "/api/runs/{run_id}/samples"): ["text/csv", "application/vnd.apache.parquet", "application/json",
                                            "application/x-mcap", "application/x-matlab-data"],
    ("get", "/api/models/{model_id}/download"): ["application/json", "text/x-c", "text/x-python"],
    ("get", "/api/runs/{run_id}/annotations"): ["application/json", "text/csv"],
}

ERROR = {
    "title": "Error",
    "type": "object",
    "required": ["detail"],
    "properties": {
        "detail": {
            "anyOf": [{"type": "string"}, {"type": "array", "items": {"$ref": "#/components/schemas/ValidationError"}}]
        },
        "field": {"type": "string", "description": "the request field at fault"},
    },
}
ERROR_STATUSES = {"400": "Bad request", "401": "Token missing or wrong", "404": "Not found",
                  "409": "Conflicts with the rig's state", "413": "Body too large", "422": "Invalid parameters"}


def _with_id(template, id_expr: str):
    if template == "$id":
        return id_expr
    if isinstance(template, dict):
        return {k: _with_id(v, id_expr) for k, v in template.items()}
    if isinstance(template, list):
        return [_with_id(v, id_expr) for v in template]
    return template


def install(app: FastAPI) -> None:
    """Make ``app.openapi()`` include :data:`LINKS` on each producer's 201 response."""
    base = app.openapi

    def openapi() -> dict:
        if app.openapi_schema:
            return app.openapi_schema
        schema = base()
        paths = schema["paths"]
        for (method, path), (param, targets) in LINKS.items():
            response = paths[path][method]["responses"].setdefault("201", {"description": "Created"})
            response["links"] = {
                paths[t_path][t_method]["operationId"]: {
                    "operationId": paths[t_path][t_method]["operationId"],
                    "parameters": {param: "$response.body#/id"}}
                for t_method, t_path in targets}
            for t_method, t_path, body in BODY_LINKS.get((method, path), ()):
                op = paths[t_path][t_method]["operationId"]
                response["links"][op] = {"operationId": op, "requestBody": _with_id(body, "$response.body#/id")}
        for (method, path), types in CONTENT_TYPES.items():
            ok = paths[path][method]["responses"]["200"]
            ok["content"] = {t: {"schema": {}} for t in types}
        components = schema.setdefault("components", {}).setdefault("schemas", {})
        components["Error"] = ERROR
        _run_params(components)
        for item in paths.values():
            for op in item.values():
                if not isinstance(op, dict) or "responses" not in op:
                    continue
                for code, description in ERROR_STATUSES.items():
                    op["responses"][code] = {"description": description, "content": {
                        "application/json": {"schema": {"$ref": "#/components/schemas/Error"}}}}
        app.openapi_schema = schema
        return schema

    app.openapi = openapi        # type: ignore[method-assign]  # FastAPI's way to extend its document


def _add_model(components: dict, model) -> dict:
    """``model``'s JSON schema as a component (its nested models too); a $ref to it."""
    doc = model.model_json_schema(ref_template="#/components/schemas/{model}")
    for name, sub in doc.pop("$defs", {}).items():
        components.setdefault(name, sub)
    components.setdefault(model.__name__, doc)
    return {"$ref": f"#/components/schemas/{model.__name__}"}


def _run_params(components: dict) -> None:
    from smasense.experiments.requests import RUN_PARAMS

    by_kind = {kind: _add_model(components, model) for kind, model in RUN_PARAMS.items()}   # one per kind, any layout
    components["RunCreate"]["properties"]["params"]["x-params-by-kind"] = by_kind
    components["CampaignCreate"]["properties"]["params"]["x-params"] = by_kind["babbling"]
