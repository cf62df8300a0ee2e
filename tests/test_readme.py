"""The README's code runs (its Python blocks and its command lines), its quickstart is what
CI runs, and its generated tables and the generated docs pages match the benchmark JSON."""

import shlex
from pathlib import Path

import numpy as np
import pytest

import pbgrid
from pbgrid.cli import main

from measure import load_script

ROOT = Path(__file__).parents[1]
README = (ROOT / "README.md").read_text()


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


def quick_table_stand_in(path):
    """A file on the nodes of tables/quick.toml with a smooth model force, standing in for
    the built table (building it takes minutes; the README's code reads it the same way)."""
    from pbgrid.interpolate import default_rule
    from pbgrid.table.spec import load_spec
    from tablefile import write_table
    from test_interpolate import smooth_data

    spec = load_spec(ROOT / "tables" / "quick.toml")
    axes = {name: np.asarray(nodes, dtype=float) for name, nodes in spec.axes.items()}
    write_table(path, axes, smooth_data(axes), fixed={"thickness": 0.0},
                attrs=default_rule(tuple(axes), nodes=axes).attributes())


def test_python_blocks_run(tmp_path, monkeypatch):
    blocks = [text for language, text in fenced_blocks() if language == "python"]
    assert len(blocks) >= 2
    monkeypatch.chdir(tmp_path)
    for code in blocks:
        if "quick.nc" in code:
            quick_table_stand_in(tmp_path / "quick.nc")
        exec(compile(code, "README.md", "exec"), {"pbgrid": pbgrid})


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


def test_quickstart_is_two_commands():
    """.ci/run executes the first fenced block under "## Quickstart": exactly two commands."""
    after = README.split("## Quickstart", 1)[1]
    block = after.split("```", 2)[1]
    commands = [line for line in block.splitlines()[1:] if line.strip()]
    assert len(commands) == 2
    # Install, then the main job: build the quick table and look a force up in it.
    assert commands[0].startswith("python -m pip install")
    assert "pbgrid table build tables/quick.toml --out quick.nc" in commands[0]
    assert "pbgrid query quick.nc" in commands[0]
    assert commands[1] == "python -m pytest"


def test_readme_is_short_and_self_contained():
    assert len(README.splitlines()) <= 250
    # A user who clones or installs pbgrid has only the repository.
    assert "](../" not in README and "shared/" not in README


def test_generated_docs_match_benchmark_json():
    """The README's accuracy and speed tables, docs/validation.md and docs/performance.md
    are what benchmarks/make_docs.py writes from the committed JSON (no hand edits)."""
    assert load_script("benchmarks/make_docs.py").main(["--check"]) == 0


def test_tests_named_in_the_docs_exist():
    """Every `test_file.py::test_name` that README.md, docs/ or the package's docstrings
    cite as a guard is a test function of that file (a rename leaves no dead reference)."""
    import re
    cited = re.compile(r"(?:tests/)?(test_\w+\.py)::(test_\w+)")
    texts = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md")),
             *sorted((ROOT / "src" / "pbgrid").rglob("*.py"))]
    missing, seen = [], 0
    for path in texts:
        for file, name in cited.findall(path.read_text()):
            seen += 1
            source = ROOT / "tests" / file
            if not source.exists() or f"def {name}(" not in source.read_text():
                missing.append(f"{path.relative_to(ROOT)}: {file}::{name}")
    assert seen > 50
    assert not missing, "\n".join(missing)
