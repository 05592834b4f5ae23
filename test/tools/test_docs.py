"""Generated docs stay in step with the code."""

from pathlib import Path

import pytest

pytest.importorskip("rclpy")

from wmr_controller.tools import docs_nodes  # noqa: E402


def test_nodes_doc_matches_the_declared_parameters():
    committed = Path(docs_nodes.DOC).read_text()
    assert committed == docs_nodes.render(), "run: python -m wmr_controller.tools.docs_nodes"
