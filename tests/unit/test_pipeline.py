"""The reproduction's pipeline: the stages' order derived from what each needs and makes (paper/pipeline.py)."""

from __future__ import annotations

import pytest

from smasense.paper.common import StageResult
from smasense.paper.pipeline import Stage, closed, ordered
from smasense.paper.reproduce import STAGES
from smasense.paper.sensitivity import SWEPT


def stage(name: str, **kw) -> Stage:
    return Stage(name, lambda c: name, lambda c: StageResult(), **kw)


def test_a_stage_runs_after_the_makers_of_what_it_needs_and_otherwise_where_it_is_listed():
    got = ordered((stage("fit", needs=("thermal_model",)), stage("free", makes=("knee_C",)),
                   stage("calibrate", makes=("thermal_model",)), stage("report", needs=("findings",)),
                   stage("campaign", needs=("thermal_model",), makes=("train",), after=("pose",)),
                   stage("pose", makes=("pose",))))
    assert [s.name for s in got] == ["free", "calibrate", "fit", "pose", "campaign", "report"]


def test_an_after_without_its_maker_does_not_hold_a_stage_back():
    assert [s.name for s in ordered((stage("campaign", after=("pose",)), stage("free", makes=("knee_C",))))] == [
        "campaign", "free"]


@pytest.mark.parametrize("stages, says", [
    ((stage("fit", needs=("thermal_model",)),), "needs ['thermal_model'], which no stage makes"),
    ((stage("a", makes=("sweep",)), stage("b", makes=("sweep",))), "made by both 'a' and 'b'"),
    ((stage("a", needs=("train",), makes=("sweep",)), stage("b", needs=("sweep",), makes=("train",))),
     "wait on each other"),
])
def test_an_order_that_cannot_be_is_refused_with_its_reason(stages, says):
    with pytest.raises(ValueError, match=says.replace("[", r"\[").replace("]", r"\]")):
        ordered(stages)


def test_a_stage_names_only_what_the_context_holds_and_its_inputs_are_not_made():
    with pytest.raises(ValueError, match="no fields of the context"):
        stage("x", makes=("thermal",))
    with pytest.raises(ValueError, match="inputs, not made"):
        stage("x", needs=("seed",))


def test_the_pipeline_is_its_own_derived_order_and_every_swept_constant_reruns_a_closed_set():
    assert ordered(STAGES) == STAGES
    made = {f for s in STAGES for f in s.makes}
    assert all(set(s.needs) - {"findings"} <= made for s in STAGES)
    for w in SWEPT:
        closed(STAGES, w.stages)
    with pytest.raises(ValueError, match="'table1' needs \\['train'\\]"):
        closed(STAGES, ("free_cycle", "table1"))
