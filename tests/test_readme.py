"""The README's code runs: its Python block and its command lines."""

import shlex
from pathlib import Path

import pytest

from pbgrid.cli import main

README = (Path(__file__).parents[1] / "README.md").read_text()


def fenced_blocks():
    """(language, text) of every fenced block, fences paired in order."""
    blocks, language, lines = [], None, []
    for line in README.splitlines():
        if line.startswith("```"):
            if language is None:
                language, lines = line[3:].strip(), []
            else:
                blocks.append((language, "\n".join(lines)))
                language = None
        elif language is not None:
            lines.append(line)
    return blocks


def test_python_block_runs():
    blocks = [text for language, text in fenced_blocks() if language == "python"]
    assert blocks
    for code in blocks:
        exec(compile(code, "README.md", "exec"), {})


def command_lines():
    for language, block in fenced_blocks():
        if language:
            continue
        for line in block.splitlines():
            line = line.split("#")[0].strip()
            if "pbgrid force" in line:
                yield line[line.index("pbgrid force"):]


@pytest.mark.parametrize("line", list(command_lines()))
def test_command_lines_run(line, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    args = shlex.split(line)[1:]
    if "--plot" in args:
        pytest.importorskip("matplotlib")
    assert main(args) == 0
    out = capsys.readouterr().out
    assert "F_total" in out
    if "--plot" in args:
        assert (tmp_path / args[args.index("--plot") + 1]).stat().st_size > 0
