"""A run as one MCAP file, for Foxglove and PlotJuggler.

Layout of the file (written with the ``mcap`` library, zstd-compressed chunks, all indexes):

- channel ``/smasense/samples``: one JSON message per sample, on a JSON-schema schema named
  ``smasense.Sample`` whose properties are the run's columns (a missing value is ``null``), each
  with its unit as the property's ``description``. Floats are written as Python's shortest
  round-trip repr, so they read back bit-identical;
- channel ``/smasense/events``: the run's annotations (``t``, ``t_end``, ``kind``, ``text``), each at
  its own time, interleaved in time order with the samples;
- ``log_time`` = ``publish_time`` = the run's start (``started_at``, UTC) + the sample's ``t``, in ns
  since the Unix epoch; ``sequence`` counts each channel's messages from 0;
- metadata records ``run`` (id, kind, status, times, end reason, rig id, parameters as JSON),
  ``rig`` (the description and its layout), ``units``, ``thermal_model`` and ``estimator`` (as
  JSON), and one attachment per estimator model in use: its ``smasense-model/1`` document.

Memory: samples are read from an iterator and the writer keeps only the open chunk (1 MiB) and
the chunk index, so a 24-hour run is written in bounded memory (``bench/export_bench.py``).
"""

from __future__ import annotations

import json
import math
from datetime import datetime, timezone
from typing import IO, Iterable

from smasense.columns import EVENTS_TOPIC, SAMPLE_SCHEMA, SAMPLES_TOPIC, Sample, sample_json_schema
from smasense.datasets.run_export import RunExport

__all__ = ["EVENTS_TOPIC", "SAMPLES_TOPIC", "run_start_ns", "write_mcap"]

EVENT_SCHEMA = "smasense.Event"
PROFILE = ""                 # no ROS profile: plain JSON channels


def run_start_ns(run: dict) -> int:
    """The run's start in ns since the Unix epoch (``started_at``, else ``created_at``; stored as naive UTC)."""
    stamp = run.get("started_at") or run.get("created_at")
    if not stamp:
        raise ValueError(f"run {run.get('id')} has no start time")
    t = datetime.fromisoformat(stamp.removesuffix("Z"))
    t = t.replace(tzinfo=timezone.utc) if t.tzinfo is None else t
    return int(t.timestamp()) * 1_000_000_000 + t.microsecond * 1000


EVENT_JSON_SCHEMA = {
    "title": EVENT_SCHEMA,
    "type": "object",
    "properties": {
        "t": {"type": "number", "description": "s"},
        "t_end": {"type": ["number", "null"], "description": "s"},
        "kind": {"type": "string"},
        "text": {"type": "string"},
    },
    "required": ["t", "t_end", "kind", "text"],
}


def _finite(v):
    return v if v is None or not isinstance(v, float) or math.isfinite(v) else None


def _metadata(export: RunExport) -> dict[str, dict[str, str]]:
    run = export.run
    meta = {"run": {"id": str(run["id"]), "kind": run["kind"], "status": run["status"],
                    "created_at": run.get("created_at") or "", "started_at": run.get("started_at") or "",
                    "ended_at": run.get("ended_at") or "", "end_reason": run.get("end_reason") or "",
                    "rig_id": run.get("rig_id") or "", "n_samples": str(run.get("n_samples") or 0),
                    "params": json.dumps(run.get("params") or {})},
            "rig": {"description": json.dumps(run.get("rig") or {}),
                    "layout": json.dumps((run.get("rig") or {}).get("layout"))},
            "units": {c: export.units.get(c, "") for c in export.columns}}
    if run.get("thermal_model") is not None:
        meta["thermal_model"] = {"json": json.dumps(run["thermal_model"])}
    if run.get("estimator") is not None:
        meta["estimator"] = {"json": json.dumps(run["estimator"]),
                             "model_ids": ",".join(str(d["id"]) for d in export.models)}
    return meta


def write_mcap(export: RunExport, out: IO[bytes], samples: Iterable[Sample] | None = None) -> int:
    """Write ``export`` (its samples, or ``samples`` in their place: a window) to the seekable binary
    file ``out``; returns the number of sample messages."""
    from mcap.writer import CompressionType, Writer

    from smasense import __version__

    columns = export.columns
    t0_ns = run_start_ns(export.run)
    writer = Writer(out, compression=CompressionType.ZSTD, enable_crcs=True, enable_data_crcs=True)
    writer.start(profile=PROFILE, library=f"smasense/{__version__}")
    samples_schema = writer.register_schema(SAMPLE_SCHEMA, "jsonschema",
                                            json.dumps(sample_json_schema(columns, export.units)).encode())
    events_schema = writer.register_schema(EVENT_SCHEMA, "jsonschema", json.dumps(EVENT_JSON_SCHEMA).encode())
    samples_channel = writer.register_channel(SAMPLES_TOPIC, "json", samples_schema, {"run_id": str(export.run["id"])})
    events_channel = writer.register_channel(EVENTS_TOPIC, "json", events_schema, {"run_id": str(export.run["id"])})

    def ns(t: float) -> int:
        return max(0, t0_ns + round(t * 1e9))

    annotations = export.annotations
    k_event = 0

    def events_until(t: float | None) -> None:
        nonlocal k_event
        while k_event < len(annotations) and (t is None or annotations[k_event]["t"] <= t):
            a = annotations[k_event]
            when = ns(a["t"])
            body = {"t": a["t"], "t_end": a.get("t_end"), "kind": a["kind"], "text": a["text"]}
            writer.add_message(events_channel, log_time=when, publish_time=when, sequence=k_event,
                               data=json.dumps(body, allow_nan=False).encode())
            k_event += 1

    n = 0
    dumps = json.JSONEncoder(allow_nan=False, separators=(",", ":")).encode
    for s in export.samples if samples is None else samples:
        t = s.get("t")
        if t is None:
            continue                          # no time: nowhere on a time line to put it
        events_until(t)
        when = ns(t)
        writer.add_message(samples_channel, log_time=when, publish_time=when, sequence=n,
                           data=dumps({c: _finite(s.get(c)) for c in columns}).encode())
        n += 1
    events_until(None)
    for name, data in _metadata(export).items():
        writer.add_metadata(name, data)
    for doc in export.models:
        writer.add_attachment(create_time=0, log_time=t0_ns, name=f"smasense_model_{doc['id']}.json",
                              media_type="application/json", data=json.dumps(doc, indent=1).encode())
    writer.finish()
    return n
