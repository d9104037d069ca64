"""The documentation cannot go stale unnoticed: every command it shows parses with today's options, the demo's list is
the Makefile's, the guide's Python example runs and prints the numbers in its comments, no doc names a path outside
the repository, and the README stays a front door."""

from __future__ import annotations

import ast
import os
import re
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import typer

from auvplan.cli import app

ROOT = Path(__file__).parents[1]
README = ROOT / "README.md"
DOCS = [README, *sorted((ROOT / "docs").rglob("*.md"))]
CURRENT = [doc for doc in DOCS if "history" not in doc.parts]  # docs/history/ records what was run then, as it was run
GROUP = typer.main.get_command(app)


def fenced_commands(text: str) -> list[str]:
    """The ``auvplan …`` command lines of the Markdown code blocks of ``text``, continuations joined, comments cut."""
    found = []
    for block in re.findall(r"^```[a-z]*\n(.*?)^```", text, flags=re.S | re.M):
        for line in block.replace("\\\n", " ").splitlines():
            line = line.strip().removeprefix("$ ")
            if line.startswith("auvplan ") and "→" not in line:  # not the README's list of steps and their outputs
                found.append(re.sub(r"\s+#.*$", "", re.sub(r"\s+", " ", line)))
    return found


def parse(command: str) -> None:
    """Parse ``command`` as ``auvplan`` would, without running it: an unknown command or option, a bad choice or a
    missing required option raises."""
    words = [re.sub(r"\$\{?\w+\}?", "1", word) for word in shlex.split(command)[1:]]  # a shell variable: a value
    args, _ = GROUP.normalised(words)
    at = next(i for i, arg in enumerate(args) if not arg.startswith("-"))
    sub = GROUP.get_command(None, args[at])
    assert sub is not None, f"no command {args[at]!r}"
    sub.make_context(args[at], list(args[at + 1:]))


def options(command: str) -> set[str]:
    """The option names of ``auvplan COMMAND`` and of ``auvplan`` itself."""
    params = [*GROUP.params, *GROUP.get_command(None, command).params]
    return {name for param in params for name in (*param.opts, *param.secondary_opts)}


@pytest.mark.parametrize("doc", CURRENT, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_command_a_doc_shows_parses_with_todays_options(doc):
    for command in fenced_commands(doc.read_text()):
        try:
            parse(command)
        except Exception as err:  # noqa: BLE001 - click's usage errors, a missing command
            pytest.fail(f"{doc.name}: {command!r}: {err}")


@pytest.mark.parametrize("doc", CURRENT, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_option_named_beside_a_command_in_the_text_exists(doc):
    for span in re.findall(r"`(auvplan [^`]+)`", doc.read_text()):
        name = span.split()[1]
        if name.startswith("-"):
            continue
        assert GROUP.get_command(None, name) is not None, f"{doc.name}: `{span}`: no command {name}"
        named = {token.split("=")[0].rstrip(",;.)") for token in span.split()[2:] if token.startswith("--")}
        assert named <= options(name), f"{doc.name}: `{span}`: {sorted(named - options(name))} not an option of {name}"


def test_a_removed_option_is_caught():
    with pytest.raises(Exception, match="--jitter"):
        parse("auvplan cycle --ocean o --scenario s.yaml -o c --jitter 0.2")


@pytest.mark.skipif(shutil.which("make") is None, reason="needs make")
def test_the_guides_demo_commands_are_what_make_demo_runs():
    printed = subprocess.run(["make", "-n", "-B", "demo", "AUVPLAN=auvplan", "DEMO_JOBS=1"], cwd=ROOT, capture_output=True,
                             text=True, timeout=60, check=True).stdout
    made = fenced_commands(f"```\n{printed}```\n")
    guide = (ROOT / "docs" / "guide.md").read_text().split("## 1. ", 1)[1].split("\n## 2. ", 1)[0]
    assert len(made) > 8 and sorted(fenced_commands(guide)) == sorted(made)


@pytest.mark.slow  # the default synthetic ocean at full resolution: ~30 s of CPU
def test_the_guides_python_example_runs_and_prints_the_numbers_in_its_comments(tmp_path):
    guide = (ROOT / "docs" / "guide.md").read_text()
    snippet = re.findall(r"^```python\n(.*?)^```", guide, flags=re.S | re.M)[0]
    (tmp_path / "examples").symlink_to(ROOT / "examples")
    env = os.environ | {"MPLBACKEND": "Agg", "OMP_NUM_THREADS": "1",
                        "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    done = subprocess.run([sys.executable, "-c", snippet], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    metrics, scores = done.stdout.strip().splitlines()[-2:]
    reward, length, hours = re.search(r"reward (\d+), (\d+) km, (\d+) h", snippet).groups()
    fleet = ast.literal_eval(metrics)  # the dict that the example prints
    assert (round(fleet["reward"]), round(fleet["travel_length_km"]), round(fleet["travel_time_h"])) == (int(reward), int(length), int(hours))
    prior, analysis = re.search(r"# ([\d.]+) → ([\d.]+) °C", snippet).groups()
    assert [f"{float(x):.3f}" for x in scores.split()] == [prior, analysis]


OUTSIDE = re.compile(r"(?<![\w.])(/work/|/tmp/|/home/|/root/|/Users/|/scratch/|~/)")  # a machine's folders, not the repository's


def anchors(doc: Path) -> set[str]:
    """The anchors GitHub gives the headings of ``doc``: lower case, punctuation but ``-`` dropped, spaces as ``-``."""
    headings = re.findall(r"^#+ (.*)$", doc.read_text(), flags=re.M)
    return {re.sub(r"[^\w\- ]", "", heading.lower()).replace(" ", "-") for heading in headings}


@pytest.mark.parametrize("doc", DOCS, ids=lambda p: str(p.relative_to(ROOT)))
def test_no_doc_names_a_path_outside_the_repository_or_links_to_nothing(doc):
    for number, line in enumerate(doc.read_text().splitlines(), 1):
        where = f"{doc.relative_to(ROOT)}:{number}"
        assert not OUTSIDE.search(line), f"{where}: {line.strip()[:120]}"
        for target, anchor in re.findall(r"\]\(([^)#\s]*)(?:#([^)\s]*))?\)", line):
            if re.match(r"[a-z]+:", target):  # a web address
                continue
            path = (doc.parent / target).resolve() if target else doc  # a relative link: in the repository, and there
            assert path.is_relative_to(ROOT) and path.exists(), f"{where}: link {target}"
            if anchor and path.suffix == ".md":
                assert anchor in anchors(path), f"{where}: no heading #{anchor} in {path.relative_to(ROOT)}"


def test_the_readme_is_a_front_door():
    lines = README.read_text().splitlines()
    assert len(lines) <= 150
    long = [line for line in lines if len(line) > 150 and not line.startswith(("|", "- [", "!["))]
    assert not long, long
    for what in ("make install", "make quickstart", "make demo", "make test", "docs/cli.md", "docs/results.md"):
        assert what in README.read_text(), what


def test_every_python_module_a_doc_runs_exists():
    import importlib.util

    sys.path.insert(0, str(ROOT))
    try:
        for doc in CURRENT:
            for module in re.findall(r"python -m ([\w.]+)", doc.read_text()):
                assert importlib.util.find_spec(module) is not None, f"{doc.relative_to(ROOT)}: python -m {module}"
    finally:
        sys.path.remove(str(ROOT))


def test_every_make_command_a_doc_shows_names_a_target_and_variables_of_the_makefile():
    makefile = (ROOT / "Makefile").read_text()
    targets = set(re.findall(r"^([\w.-]+(?: [\w.-]+)*):(?!=)", makefile, flags=re.M))
    targets = {name for group in targets for name in group.split()}
    variables = set(re.findall(r"^(\w+)\s*[?:+]?=", makefile, flags=re.M))
    for doc in CURRENT:
        for block in re.findall(r"^```[a-z]*\n(.*?)^```", doc.read_text(), flags=re.S | re.M):
            for line in block.replace("\\\n", " ").splitlines():
                if not line.strip().startswith("make "):
                    continue
                words = shlex.split(re.sub(r"\s+#.*$", "", line.strip()))
                for word in words[1:]:
                    if "=" in word:
                        assert word.split("=")[0] in variables, f"{doc.name}: {line.strip()}: no variable {word.split('=')[0]}"
                    elif not word.startswith("-"):
                        assert word in targets, f"{doc.name}: {line.strip()}: no target {word}"


def test_results_stay_curated():
    assert len((ROOT / "docs" / "results.md").read_text().splitlines()) <= 250


@pytest.mark.parametrize("doc", [README, *sorted((ROOT / "docs").glob("*.md"))], ids=lambda p: str(p.relative_to(ROOT)))
def test_headings_name_topics_not_issues_or_dates(doc):
    """Dated entries belong in docs/history/, whose files keep their provenance in their first line."""
    dated = re.findall(r"^#+ .*(?:issue #?\d|\d{4}-\d\d-\d\d).*$", doc.read_text(), flags=re.M | re.I)
    assert not dated, dated


HEADLINE = {  # the planner's row in results.md, in the README, and its key in the stored gains
    "info-greedy": ("info-greedy (serial)", "info-greedy (serial score)"),
    "info-rollout": ("info-rollout (serial)", "info-rollout (serial score)"),
    "GE-D3QN (info)": ("GE-D3QN (info)", "GE-D3QN (info), 3000 episodes of `examples/train/cpu.yaml`"),
    "GE-D3QN (info) + rollout": ("GE-D3QN (info) + rollout", "GE-D3QN (info) + rollout"),
    "oracle": ("oracle", "oracle (truth-aware, benchmark only)"),
}


def table_rows(text: str, first_cell: str) -> list[list[str]]:
    """The cells of the Markdown table rows of ``text`` whose first cell is ``first_cell`` (bold marks dropped)."""
    rows = []
    for line in text.splitlines():
        cells = [cell.strip().replace("**", "") for cell in line.strip().strip("|").split("|")]
        if line.startswith("|") and cells[0] == first_cell:
            rows.append(cells)
    return rows


def test_the_headline_table_is_what_the_stored_per_truth_gains_give():
    """results.md's first table (and the README's copy of it) recomputed from docs/history/data/twins/ocean120–127.json."""
    import json

    from auvplan.stats import mean_ci

    oceans = range(120, 128)
    per_ocean = {}
    for seed in oceans:
        gains = json.loads((ROOT / "docs" / "history" / "data" / "twins" / f"ocean{seed}.json").read_text())
        for key in HEADLINE:
            per_ocean.setdefault(key, []).append(sum(truth[key] for truth in gains.values()) / len(gains))
    oracle = sum(per_ocean["oracle"]) / len(oceans)
    results = (ROOT / "docs" / "results.md").read_text().split("\n## 1. ", 1)[1].split("\n## 2. ", 1)[0]
    readme = README.read_text().split("\n## What it finds", 1)[1].split("\n## ", 1)[0]
    for key, (row, readme_label) in HEADLINE.items():
        mean, half = mean_ci(per_ocean[key])
        summary = [f"{mean:+.1f} ± {half:.1f} %", f"{100 * mean / oracle:.0f} %"]
        [cells] = table_rows(results, row)
        assert cells[1:9] == [f"{gain:+.1f}" for gain in per_ocean[key]] and cells[9:] == summary, (row, cells)
        [cells] = table_rows(readme, readme_label)
        assert cells[1:] == summary, (readme_label, cells)
