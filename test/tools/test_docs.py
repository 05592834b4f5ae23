"""Generated documents stay in step with the code."""

import re

import pytest

from wmr_controller.tools import gen_docs


@pytest.mark.parametrize("path", sorted(gen_docs.outputs(), key=str), ids=lambda p: p.name)
def test_generated_document_matches_the_code(path):
    assert path.read_text() == gen_docs.outputs()[path], (
        "run: python -m wmr_controller.tools.gen_docs"
    )


REPO = gen_docs.DOCS_DIR.parent
SOURCE_REF = re.compile(r"`([\w./-]+\.(?:py|yaml|json|sh|md|msg))(?:::[^`]*)?`")
GENERATED = ("runs/", "bag/", "bag_", "report/", "out/", "tmp/")  # outputs a command writes


def _source_refs():
    docs = [REPO / "README.md", *sorted((REPO / "docs").rglob("*.md"))]
    for doc in docs:
        for number, line in enumerate(doc.read_text().splitlines(), 1):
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
