"""The command line as a package: one module per command, the shared flags declared once, the domain's names
where the parser names them without importing the domain (smasense/cli/)."""

from __future__ import annotations

import pytest

from smasense.cli import COMMANDS, build_parser, export, main, simulate


def test_every_command_is_one_module_that_declares_its_parser_and_runs_it():
    parser = build_parser()
    names = set(parser._subparsers._group_actions[0].choices)     # type: ignore[union-attr]
    assert names == {"serve", "simulate", "emulate", "prepare", "import", "export", "reproduce", "twin"}
    assert all(callable(c.add) and callable(c.run) for c in COMMANDS)


@pytest.mark.parametrize("argv", [["serve"], ["simulate", "--out", "x.csv"], ["emulate"], ["reproduce", "--out", "o"],
                                  ["import", "f.csv"], ["export", "1", "--out", "x.csv"], ["twin", "check", "a.csv"]])
def test_the_shared_flags_mean_the_same_on_every_command_that_takes_them(argv):
    args = build_parser().parse_args(argv)
    assert args.log_level in ("debug", "info", "warning", "error")
    for flag in ("seed", "bench_seed", "db", "sim_params", "progress", "quiet", "scheduler", "scheduler_timeout"):
        if hasattr(args, flag):
            assert getattr(args, flag) is not True        # every one off or unset unless given


def test_the_parser_names_the_domains_kinds_and_formats_as_the_domain_does():
    from smasense.control.batch import SIMULATE_KINDS
    from smasense.datasets.exports import EXPORT_FORMATS
    from smasense.twin.identify import METHODS

    assert simulate.KINDS == list(SIMULATE_KINDS)
    assert export.FORMATS == list(EXPORT_FORMATS)
    assert build_parser().parse_args(["twin", "fit", "f.csv", "--out", "t.toml"]).method == METHODS[0]
    for method in METHODS:
        assert build_parser().parse_args(["twin", "check", "f.csv", "--method", method]).method == method


def test_a_fault_named_on_the_command_line_is_the_body_the_emulator_takes():
    from smasense.emulate.emulator import fault_from_spec

    assert fault_from_spec("psu.mute") == {"psu": {"mute": True}}
    assert fault_from_spec("thermocouple.fwd.silent") == {"thermocouple": {"fwd": {"silent": True}}}
    with pytest.raises(ValueError, match="GROUP.FAULT"):
        fault_from_spec("psu")


def test_a_refusal_is_exit_code_2_with_the_commands_name_and_reason(capsys, tmp_path):
    assert main(["simulate", "--out", str(tmp_path / "x.txt")]) == 2
    assert capsys.readouterr().err.strip() == "smasense simulate: --out must end in .csv or .parquet"
    assert main(["twin", "check", str(tmp_path / "none.csv"), "--out", str(tmp_path)]) == 2
    assert capsys.readouterr().err.startswith("smasense twin check: --out: ")


def test_the_simulate_kinds_are_refused_by_name_where_they_are_run():
    from smasense.control.batch import simulate as run

    with pytest.raises(ValueError, match="no simulated kind 'walk'"):
        run("walk", duration_s=1.0, seed=0)
