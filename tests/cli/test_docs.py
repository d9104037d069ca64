"""docs/cli.md is what the command line's --help says now (auvplan.cli.docs generates it)."""

from __future__ import annotations

from auvplan.cli import docs


def test_the_committed_command_reference_is_what_the_generator_writes_now():
    assert docs.DOC.read_text() == docs.render(), "docs/cli.md is stale: run python -m auvplan.cli.docs"


def test_the_reference_has_every_commands_help_and_its_options():
    text = docs.render()
    for name in docs.commands():
        assert f"## `auvplan {name}`" in text and f"Usage: auvplan {name} [OPTIONS]" in text
    assert "--compare" in text.split("## `auvplan assimilate`")[1].split("## `auvplan report`")[0]


def test_the_check_exits_1_on_a_stale_file_and_0_on_a_fresh_one(tmp_path, capsys):
    stale = tmp_path / "cli.md"
    stale.write_text("# old\n")
    assert docs.main(["--check", "-o", str(stale)]) == 1
    assert "python -m auvplan.cli.docs" in capsys.readouterr().err
    assert docs.main(["-o", str(stale)]) == 0 and docs.main(["--check", "-o", str(stale)]) == 0
