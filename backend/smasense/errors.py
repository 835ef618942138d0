"""The errors a request can meet, in one place, with the HTTP status each becomes.

Raised by the services (storage, the live session, experiments, the estimator registry, dataset
imports) and mapped once by the app (``api/app.py``); the routes never translate them. Errors that
stay inside one layer (a fit that fails, a rig that does not answer) live beside their code and are
turned into one of these where they reach a request.
"""

from __future__ import annotations


class ParamError(ValueError):
    """A request parameter is wrong (HTTP 422); ``field`` names it (dotted, as the request spells it)."""

    def __init__(self, field: str, message: str) -> None:
        super().__init__(f"{field}: {message}")
        self.field, self.message = field, message


class DatasetError(ValueError):
    """An uploaded or imported file cannot be taken (HTTP 422); nothing of it is stored."""


class RunNotFound(LookupError):
    """No run has that id (HTTP 404)."""


class ModelNotFound(LookupError):
    """No model (estimator or thermal) has that id (HTTP 404)."""


class CampaignNotFound(LookupError):
    """No campaign has that id (HTTP 404)."""


class JobNotFound(LookupError):
    """No job has that id on this server (HTTP 404): jobs live as long as the server, the newest kept."""


class RunConflict(RuntimeError):
    """Another run is active (HTTP 409)."""


class ControlConflict(RuntimeError):
    """A run commands the rig; manual output is refused (HTTP 409)."""


class CommandRejected(ValueError):
    """A command outside the rig's limits (HTTP 422)."""


class Busy(RuntimeError):
    """The server is doing as much of this work at once as it allows; try again (HTTP 503)."""


HTTP_STATUS: dict[type[Exception], int] = {
    ParamError: 422, DatasetError: 422, CommandRejected: 422,
    RunNotFound: 404, ModelNotFound: 404, CampaignNotFound: 404, JobNotFound: 404,
    RunConflict: 409, ControlConflict: 409, Busy: 503,
}
