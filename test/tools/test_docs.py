"""Generated documents stay in step with the code."""

import pytest

from wmr_controller.tools import gen_docs


@pytest.mark.parametrize("path", sorted(gen_docs.outputs(), key=str), ids=lambda p: p.name)
def test_generated_document_matches_the_code(path):
    assert path.read_text() == gen_docs.outputs()[path], (
        "run: python -m wmr_controller.tools.gen_docs"
    )
