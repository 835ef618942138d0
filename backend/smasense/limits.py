"""How much work one request may ask for: every number a request sets that sizes the server's work,
bounded here, once.

The request schemas (``api/schemas.py``, the run parameters in ``control/plans.py``) publish these as
their ``maximum``/``maxItems``, so a bad value is a 422 naming the field before anything runs; the
services check the bounds a schema cannot see (rows a fit would load, cells of a campaign grid,
pushes in progress). ``docs/reliability.md`` lists them with the cost of the largest allowed request.
"""

from __future__ import annotations

from typing import Annotated

from pydantic import Field

RUN_ID_MAX = 2**62                 # ids are positive integers below this
# any stored record's id in a request body (runs, thermal models, models), wherever it sits: a field, a
# list's item, a dict's value (a value of 2^63 in a per-actuator dict once reached the database: a 500)
RecordId = Annotated[int, Field(ge=1, le=RUN_ID_MAX)]

# estimators and analyses
MAX_RUN_IDS = 64                   # runs one fit, sweep, comparison or threshold calibration reads
MAX_TRAINING_ROWS = 2_000_000      # samples those runs may hold together (checked before loading)
MAX_DEGREE = 8                     # polynomial degree m (ill-conditioned and overfitted above)
MAX_SWEEP_DEGREE = 6               # the T_max sweep fits two models per level
MAX_FOLDS = 20                     # cross-validation folds (each is one more fit)
MAX_SWEEP_LEVELS = 200             # T_max values one sweep visits
MAX_FAMILIES = 4                   # families one comparison fits (each at most once)
MAX_SURFACE_POINTS = 120           # grid points per axis of a model's prediction surface
MAX_INPUTS = 8                     # columns a model reads (a pair's T and R per coil, and theta)
MAX_FIT_WORK_S = 120.0             # a request's fits, estimated before any data is loaded (training.fit_cost_s)
T_MAX_RANGE_C = (0.0, 400.0)       # any T_max a request names, degC

# runs and campaigns
MAX_SETPOINTS = 10_000             # babbling setpoints (given or drawn)
MAX_STEPS = 1_000                  # thermal-calibration voltage steps
MAX_RUN_S = 7 * 24 * 3600.0        # a run's planned duration, s
MAX_SEED = 2**63 - 1               # seeds are non-negative integers up to this
MAX_CAMPAIGN_RUNS = 64             # cells of a campaign grid (plates x T_max)

# reading recorded data
MAX_UPLOAD_ROWS = 2_000_000        # rows of one uploaded dataset (about 28 h at 20 Hz)
MAX_IMPORT_MIB = 6144              # the import worker's address space (datasets/worker.py): a parse's memory
MAX_HEADER_LINE_BYTES = 65_536     # an ezloophw header line (ctrl_params: the group's logger writes ~600 bytes)
MAX_RUN_PARAMS_BYTES = 65_536      # a run's params as stored (JSON): notes and settings, not data
MAX_LISTED_TEXT = 200              # characters of a text parameter a run listing shows (the run itself: all)
MAX_POINTS = 1_000_000             # rows of a decimated window
MAX_JSON_ROWS = 200_000            # rows of a whole run as JSON (CSV and Parquet stream any length)
MAX_ABS_T_S = 1e9                  # any t0/t1 of a window, s
MAX_MAT_CELLS = 32_000_000         # samples x columns of one .mat export, held in memory (256 MB of doubles)
MAT_BUILDS_AT_ONCE = 1             # .mat exports built at once; the others wait for their turn ...
MAT_WAIT_S = 300.0                 # ... this long, then get a 503

# the simulator's scenario
MAX_ACTIVE_LOADS = 32              # finger pushes and pads in progress at once
