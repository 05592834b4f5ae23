"""The documents are reference: generated ones stay in step with the code, every module,
name, test and path they mention exists, and they hold no development history (commit
tables, "Round N")."""

import ast
import importlib.util
import re
from functools import cache
from pathlib import Path

import pytest
import yaml

from wmr_controller.tools import gen_docs


@pytest.mark.parametrize("path", sorted(gen_docs.outputs(), key=str), ids=lambda p: p.name)
def test_generated_document_matches_the_code(path):
    assert path.read_text() == gen_docs.outputs()[path], (
        "run: python -m wmr_controller.tools.gen_docs"
    )


REPO = gen_docs.DOCS_DIR.parent
DOCS = [REPO / "README.md", *sorted((REPO / "docs").rglob("*.md"))]
DOCS += [REPO / "CHANGELOG.md"] if (REPO / "CHANGELOG.md").is_file() else []
SOURCE_REF = re.compile(r"`([\w./-]+\.(?:py|yaml|json|sh|md|msg))(?:::[^`]*)?`")
GENERATED = ("runs/", "bag/", "bag_", "report/", "out/", "tmp/")  # outputs a command writes
PACKAGES = ("wmr_controller", "wmr_sim")
SOURCE_FOLDERS = (*PACKAGES, "test", "bench")
FILE_SUFFIXES = {"py", "yaml", "yml", "json", "sh", "md", "msg", "mcap", "zstd", "txt", "xml",
                 "png", "csv", "cfg", "toml", "db3", "so"}  # fmt: skip
# Dotted names of other projects' classes the docs name (they are no module of ours)
EXTERNAL_CLASSES = {"Clock", "AnyReader", "Reader", "SSHCluster", "SeedSequence", "Channel"}
ROS_INTERFACES = {"msg", "srv", "action"}  # pkg.msg.Type: a ROS type, not a module


def _lines():
    for doc in DOCS:
        for number, line in enumerate(doc.read_text().splitlines(), 1):
            yield doc, number, line


def _source_refs():
    for doc, number, line in _lines():
        for ref in SOURCE_REF.findall(line):
            yield doc, number, ref


def test_every_file_the_documents_name_exists():
    """A path the README or docs/ name in backticks is a file of the repository (from its
    root, the document's folder, config/ or wmr_controller/); a bare *.py name is a module."""
    names = {p.name for p in REPO.rglob("*.py") if ".venv" not in p.parts}
    missing = []
    for doc, number, ref in _source_refs():
        if "/" not in ref:
            if ref.endswith(".py") and ref not in names:
                missing.append(f"{doc.name}:{number}: {ref}")
            continue
        if ref.startswith(GENERATED) or ref.startswith("/"):
            continue
        if not any(
            (base / ref).exists()
            for base in (REPO, doc.parent, REPO / "config", REPO / "wmr_controller")
        ):
            missing.append(f"{doc.name}:{number}: {ref}")
    assert not missing, "\n".join(missing)


# A path in prose, outside backticks too: the repository's folders and what is under them
FOLDERS = ["wmr_controller", "wmr_sim", "test", "bench", "config", "scripts", "docs"]
FOLDERS += sorted(p.parent.name for p in (REPO / "wmr_controller").glob("*/__init__.py"))
PROSE_PATH = re.compile(rf"(?<![\w/.-])((?:{'|'.join(FOLDERS)})/[\w./*-]*[\w*])")


def test_every_repository_path_in_prose_exists():
    """A path under one of the repository's folders, in backticks or not, exists (a file or
    a folder; a glob such as plan_*.py matches one)."""
    missing = []
    for doc, number, line in _lines():
        for ref in PROSE_PATH.findall(line):
            ref = ref.rstrip(".")
            base = ref.split("::")[0]
            module = re.sub(r"\.[A-Za-z_]\w*$", ".py", base)  # common/process.exit_without_teardown
            if base.startswith(GENERATED) or any(
                any(root.glob(base)) or (root / module).is_file()
                for root in (REPO, doc.parent, REPO / "config", REPO / "wmr_controller")
            ):
                continue
            missing.append(f"{doc.name}:{number}: {ref}")
    assert not missing, "\n".join(missing)


class Module:
    """What a module defines: its top-level names, each class's members."""

    def __init__(self, path: Path):
        tree = ast.parse(path.read_text())
        self.names: set[str] = set()
        self.classes: dict[str, set[str]] = {}
        for node in tree.body:
            self.names |= _bound(node)
            if isinstance(node, ast.ClassDef):
                self.classes[node.name] = _members(node)


def _bound(node) -> set[str]:
    if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
        return {node.name}
    if isinstance(node, (ast.Import, ast.ImportFrom)):
        return {(a.asname or a.name).split(".")[0] for a in node.names}
    if isinstance(node, (ast.Assign, ast.AnnAssign, ast.AugAssign)):
        targets = node.targets if isinstance(node, ast.Assign) else [node.target]
        return {n.id for t in targets for n in ast.walk(t) if isinstance(n, ast.Name)}
    if isinstance(node, (ast.If, ast.Try)):  # guarded definitions
        inner = [*node.body, *getattr(node, "orelse", []), *getattr(node, "finalbody", [])]
        inner += [n for h in getattr(node, "handlers", []) for n in h.body]
        return set().union(*(_bound(n) for n in inner)) if inner else set()
    return set()


def _members(cls: ast.ClassDef) -> set[str]:
    out = set().union(*(_bound(n) for n in cls.body)) if cls.body else set()
    for node in ast.walk(cls):  # attributes its methods set: self.x = ...
        if isinstance(node, ast.Attribute) and isinstance(node.ctx, ast.Store):
            if isinstance(node.value, ast.Name) and node.value.id == "self":
                out.add(node.attr)
    return out


@cache
def modules() -> dict[str, Module]:
    """{dotted name: Module} of the packages, the tests and the benchmarks."""
    out = {}
    for folder in SOURCE_FOLDERS:
        for path in sorted((REPO / folder).rglob("*.py")):
            parts = path.relative_to(REPO).with_suffix("").parts
            name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
            out[name] = Module(path)
    return out


def _candidates(prefix: str) -> list[str]:
    """Modules a dotted prefix may name: in full, or from a folder of a package down
    (``sim.metrics``, ``run_report``)."""
    return [m for m in modules() if m == prefix or m.endswith("." + prefix)]


def _resolves(parts: list[str]) -> bool:
    """The dotted name is a module, or a module's name, or a member of one of its classes."""
    for cut in range(len(parts), 0, -1):
        for module in _candidates(".".join(parts[:cut])):
            if _attributes_resolve(modules()[module], parts[cut:]):
                return True
    return False


def _attributes_resolve(module: Module, rest: list[str]) -> bool:
    if not rest:
        return True
    if rest[0] not in module.names:
        return False
    if len(rest) > 1 and rest[0] in module.classes:
        return rest[1] in module.classes[rest[0]]
    return True  # a member of an instance, a function's attribute: not checked further


def _class_member_resolves(parts: list[str]) -> bool:
    owners = [m.classes[parts[0]] for m in modules().values() if parts[0] in m.classes]
    return any(len(parts) == 1 or parts[1] in members for members in owners)


@cache
def _parameter_namespaces() -> set[str]:
    """First parts of the dotted names of the nodes' parameters (``lockstep.lag``) and of the
    scenarios' keys (``controller.type``): such a name is a setting, not a module."""
    names = set()
    for path in (REPO / "config").rglob("*.yaml"):  # scenarios: controller.type, robot.mass
        data = yaml.safe_load(path.read_text())
        if isinstance(data, dict):
            names |= {key for key, value in data.items() if isinstance(value, dict)}
    for path in (REPO / "docs" / "parameters").glob("*.yaml"):
        for node in yaml.safe_load(path.read_text()).values():
            names |= {key for key, value in node.items() if "type" not in value}
    return names


# a dotted name, or a module's path with a name after it (common/process.exit_without_teardown)
DOTTED = re.compile(r"(?<![\w./])((?:\w+/)*[A-Za-z_]\w*(?:\.[A-Za-z_]\w*)+)(\(\S*\))?")
CAMEL = re.compile(r"^_?[A-Z]")


def _dotted_refs():
    """(doc, line, dotted name, called) of the names in backticks that read as Python, and
    of wmr_controller.x / wmr_sim.x anywhere."""
    for doc, number, line in _lines():
        spans = re.findall(r"`([^`]+)`", line)
        spans += re.findall(r"(?<![`\w])((?:wmr_controller|wmr_sim)\.[\w.]*\w)", line)
        for span in spans:
            m = DOTTED.match(span.strip())
            if m:
                yield doc, number, m.group(1), bool(m.group(2))


def _checked(parts: list[str], called: bool) -> bool:
    """Whether a dotted name reads as a reference to our code (not a parameter, a message
    field, a file name or another project's module)."""
    head = parts[0]
    if set(parts[1:]) & FILE_SUFFIXES or (len(parts) > 2 and parts[1] in ROS_INTERFACES):
        return False  # a file: test_every_file_the_documents_name_exists
    if head in PACKAGES or any(c.split(".")[-1] == head for c in modules()):
        return head not in _parameter_namespaces() or called or any(map(CAMEL.match, parts))
    if CAMEL.match(head):
        return head not in EXTERNAL_CLASSES
    if (REPO / head).is_dir():
        return True  # a folder of the repository named as a module: never right
    spec = importlib.util.find_spec(head)
    if spec is not None:
        return False  # another project's module
    return any(map(CAMEL.match, parts[1:])) or called  # module.Class of no module we have


def test_every_module_and_name_the_documents_mention_exists():
    """wmr_controller.x.y, wmr_sim.x, and the shorter forms in backticks (``sim.metrics``,
    ``common/process.exit_without_teardown``, ``TrackingController.sample``) name a module
    of the repository, a name it defines, or a member of one of its classes."""
    missing = []
    for doc, number, name, called in _dotted_refs():
        parts = re.split(r"[./]", name)
        if not _checked(parts, called):
            continue
        found = _class_member_resolves(parts) if CAMEL.match(parts[0]) else _resolves(parts)
        if not found:
            missing.append(f"{doc.name}:{number}: {name}")
    assert not missing, "\n".join(missing)


def test_every_name_beside_a_module_is_defined_there():
    """A module's path and a name after it (`nodes/qos.py` `readers_unmatched`): the module
    defines the name, or one of its classes has it."""
    missing = []
    pair = re.compile(r"`([\w/]+)\.py` `([A-Za-z_]\w*(?:\.\w+)*)(?:\(\))?`")
    for doc, number, line in _lines():
        for path, name in pair.findall(line):
            candidates = _candidates(path.replace("/", "."))
            parts = name.split(".")
            if not any(
                _attributes_resolve(modules()[m], parts)
                or any(parts[0] in members for members in modules()[m].classes.values())
                for m in candidates
            ):
                missing.append(f"{doc.name}:{number}: {path}.py {name}")
    assert not missing, "\n".join(missing)


@cache
def _tests_of(file_name: str) -> list[str]:
    return [
        n.name
        for path in (REPO / "test").rglob(file_name)
        for n in ast.walk(ast.parse(path.read_text()))
        if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef)) and n.name.startswith("test")
    ]


def test_every_test_the_documents_name_exists():
    """`test_x.py::test_name` (``...`` for an elided part, ``[id]`` for a parameter), and a
    bare `::test_name` after it on the line, name a test function of that file."""
    missing = []
    ref = re.compile(r"(test_\w+\.py)?`?::`?([\w.]+)")
    for doc, number, line in _lines():
        file_name = None
        for named, name in ref.findall(line):
            file_name = named or file_name  # a bare `::name` is of the file named before it
            if file_name is None:
                continue
            pieces = [re.escape(p) for p in name.split("...")]
            pattern = ".*".join(pieces) + (".*" if name.endswith("...") else "")
            if not any(re.fullmatch(pattern, t) for t in _tests_of(file_name)):
                missing.append(f"{doc.name}:{number}: {file_name}::{name}")
    assert not missing, "\n".join(missing)


COMMIT = re.compile(r"(?<![\w-])(?=[0-9a-f]*[a-f])(?=[0-9a-f]*[0-9])[0-9a-f]{7,40}(?![\w-])")
HANDFUL = 5


def test_the_documents_hold_no_commit_history():
    """Docs are reference, not run logs: no table of commits (at most a handful of commit
    ids in any document), no "Round N" sections."""
    too_many, rounds = [], []
    for doc in DOCS:
        ids = COMMIT.findall(doc.read_text())
        if len(ids) > HANDFUL:
            too_many.append(f"{doc.relative_to(REPO)}: {len(ids)} commit-like ids ({ids[:5]} ...)")
        for number, line in enumerate(doc.read_text().splitlines(), 1):
            if re.match(r"#+ .*\bRounds? \d+", line):
                rounds.append(f"{doc.relative_to(REPO)}:{number}: {line}")
    assert not too_many + rounds, "\n".join(too_many + rounds)
