"""The library's shape: no import cycle, short module docstrings, one list of Table I's methods, records out
of the code (figures link the experiments record, no commit hashes), and a README that shows the committed table."""

from __future__ import annotations

import ast
import json
import re
from pathlib import Path

import pytest

from tsnvae_lite import methods, paths
from tsnvae_lite.experiments import reproduce

LIBRARY = paths.ROOT / "tsnvae_lite"
MODULES = sorted(LIBRARY.rglob("*.py"))
RECORD = paths.DOCS / "experiments.md"
HASH = re.compile(r"\b(?=[0-9a-f]*[0-9])(?=[0-9a-f]*[a-f])[0-9a-f]{7,40}\b")  # commit-like: hex with digits and letters


def module_name(path: Path) -> str:
    parts = path.relative_to(paths.ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imported(path: Path) -> set[str]:
    """The kit's modules ``path`` imports, at the top or inside a function."""
    names, own = set(), module_name(path)
    package = own if path.name == "__init__.py" else own.rpartition(".")[0]
    known = {module_name(p) for p in MODULES}
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                base = ".".join(package.split(".")[: len(package.split(".")) - node.level + 1]
                                + ([base] if base else []))
            names.add(base)
            names |= {f"{base}.{alias.name}" for alias in node.names}
    return {name for name in names if name in known and name != own}


def test_no_module_of_the_library_imports_itself_through_others():
    graph = {module_name(p): imported(p) for p in MODULES}
    # a package's __init__ importing its own submodules is how a package is made, not a cycle
    edges = {m: {d for d in deps if not m.startswith(d + ".")} for m, deps in graph.items()}
    state: dict[str, int] = {}

    def visit(module: str, trail: list[str]) -> None:
        state[module] = 1
        for dep in sorted(edges.get(module, ())):
            if state.get(dep) == 1:
                pytest.fail("import cycle: " + " -> ".join(trail[trail.index(dep):] + [dep]))
            if not state.get(dep):
                visit(dep, trail + [dep])
        state[module] = 2

    for module in sorted(edges):
        if not state.get(module):
            visit(module, [module])


# The pipeline's layers, bottom up: a module imports only its own layer and those below.
LAYERS = (
    ("tsnvae_lite", "paths", "files", "archives", "gl", "runmode", "limits", "methods", "settings", "compute",
     "control", "latent_metrics"),
    ("sim", "data", "checkpoints", "models"),  # the cell and its sensors, the data protocol, the world models
    ("train", "baselines"),  # training the world models; the CFIL baselines
    ("insertion_trials",),  # Experiment 2, over any method
    # the pipelines, the lessons' tools, the browser, the class hub
    ("experiments", "teaching", "viz", "doctor", "classhub"),
    ("cli", "__main__"),
)


def layer(module: str) -> int:
    parts = module.split(".")
    name = parts[1] if len(parts) > 1 else parts[0]
    return next(i for i, names in enumerate(LAYERS) if name in names)


def test_no_import_runs_back_up_the_layers():
    upward = [f"{module_name(p)} imports {dep}" for p in MODULES for dep in imported(p)
              if layer(dep) > layer(module_name(p))]
    assert not upward, upward


def test_the_checking_code_imports_the_catalogue_at_the_top():
    tree = ast.parse((LIBRARY / "teaching" / "exercises.py").read_text())
    top = {node.module for node in tree.body if isinstance(node, ast.ImportFrom)}
    assert "tsnvae_lite.teaching.catalogue" in top


@pytest.mark.parametrize("path", MODULES, ids=lambda p: str(p.relative_to(paths.ROOT)))
def test_module_docstrings_say_what_and_why_in_at_most_15_lines(path):
    doc = ast.get_docstring(ast.parse(path.read_text()), clean=False) or ""
    assert len(doc.strip().splitlines()) <= 15, f"{path}: a {len(doc.splitlines())}-line docstring"


def _texts():
    for path in MODULES + sorted(paths.ROOT.glob("bench/*.py")) + [paths.ROOT / "README.md", RECORD]:
        yield path, path.read_text()
    for path in sorted(paths.SOLUTIONS.glob("*.ipynb")):  # cell sources only: cell ids are hex too
        yield path, "\n".join("".join(cell["source"]) for cell in json.loads(path.read_text())["cells"])


def test_no_commit_hash_in_code_notebooks_readme_or_record():
    digests = re.compile(r"\(sha1 [0-9a-f]{8}\)")  # the record's digests of the references it quotes, not commits
    found = [f"{path.name}: {match}" for path, text in _texts() for match in HASH.findall(digests.sub("", text))]
    assert not found, found


def test_every_link_to_the_record_names_an_entry_of_it():
    anchors = set(re.findall(r"^## ([\w-]+)$", RECORD.read_text(), re.M))
    links = {(path.name, anchor) for path, text in _texts() for anchor in re.findall(r"experiments\.md#([\w-]+)", text)}
    assert links and not {link for link in links if link[1] not in anchors}


def test_every_record_entry_names_a_kept_command_for_its_figures():
    entries = re.split(r"^## ", RECORD.read_text(), flags=re.M)[1:]
    assert len(entries) >= 15
    for entry in entries:
        name, commands = entry.split("\n", 1)[0], re.findall(r"`python ([^`]+)`", entry.split("**Command.**")[-1])
        assert "**Claim.**" in entry and "**Status.**" in entry and commands, name
        for command in commands:  # a kept script or the kit's own command, nothing that was thrown away
            script = command.split()[0]
            assert script in ("-m", "-c") or (paths.ROOT / script).exists(), (name, command)
        assert not re.search(r"one-off|not kept|by hand|not rerun", entry, re.I), name


def test_the_library_quotes_no_measurement_without_linking_the_record():
    # a figure compared with another ("0.39 against 0.58 mm", "fell from", "39 of 40") belongs in the record
    suspicious = re.compile(r"\d(\.\d+)? (mm|ms)\b.*\b(against|instead of|fell|rose)\b|\bagainst \d+(\.\d+)? (mm|ms)\b"
                            r"|\b\d+ of 40\b|\b\d+/40\b|[Mm]easured: ")
    lines = [f"{p.relative_to(paths.ROOT)}:{i}: {line.strip()}" for p in MODULES
             for i, line in enumerate(p.read_text().splitlines(), 1)
             if suspicious.search(line) and "experiments.md" not in line]
    assert not lines, lines


def test_the_method_list_is_written_once():
    holders = [p.name for p in MODULES if all(f'"{name}"' in p.read_text() for name in methods.NAMES)]
    assert holders == ["methods.py"], holders  # a lesson may name the methods it trains, not list them all
    assert methods.NAMES == methods.WORLD_MODELS + methods.CFIL_METHODS and len(set(methods.NAMES)) == 9


def test_the_readme_is_short_and_shows_the_committed_table():
    readme = (paths.ROOT / "README.md").read_text()
    assert len(readme.splitlines()) < 200
    shown = readme.split(reproduce.BEGIN_TABLE, 1)[1].split(reproduce.END_TABLE, 1)[0].strip()
    assert shown == reproduce.reference_table(paths.REFERENCE_RESULTS / "table1.md")
    for method in methods.METHODS:  # the table is Table I: every row, with the paper's figures beside the kit's
        assert f"| `{method.name}` | " in shown and method.paper_accuracy_mm in shown


LAB_NOTEBOOK = re.compile(r"last run|last table|previous run|an earlier model|once left|in the kit's \d+-minute runs",
                          re.I)  # a measurement from another run, told as a story


def test_the_lessons_speak_of_this_run_not_of_earlier_ones():
    found = [f"{path.name}: {match.group(0)}" for path, text in _texts() if path.suffix == ".ipynb"
             for match in LAB_NOTEBOOK.finditer(text)]
    assert not found, found


def test_every_departure_from_the_paper_links_a_record_entry_or_a_result():
    departures = (paths.DOCS / "departures.md").read_text()
    anchors = set(re.findall(r"^## ([\w-]+)$", RECORD.read_text(), re.M))
    rows = [line for line in departures.splitlines() if line.startswith("| ") and not line.startswith("| what")]
    assert len(rows) >= 10
    for row in rows:
        links = re.findall(r"\]\(([^)]+)\)", row)
        assert links and all(link.split("#")[1] in anchors if "#" in link else (paths.DOCS / link).exists()
                             for link in links), row
