"""The executed blocks of the documents in ``test_docs.SECOND`` (see tests/test_docs.py).

They run here, in a test file of their own, so that ``pytest -n 2 --dist loadfile`` gives the
two halves of the documents to two workers.
"""

from __future__ import annotations

import pytest

from test_docs import SECOND_BLOCKS, Block, doc_sessions, run_doc_block  # noqa: F401


@pytest.mark.parametrize("block", SECOND_BLOCKS, ids=[b.id for b in SECOND_BLOCKS])
def test_doc_block_runs(block: Block, doc_sessions):  # noqa: F811
    run_doc_block(block, doc_sessions)


def test_this_file_runs_the_second_half():
    from test_docs import SECOND

    assert SECOND_BLOCKS and {b.doc.name for b in SECOND_BLOCKS} <= SECOND
