"""Every table in the README and docs is the one its results files render now."""

import pytest

from morph_gym_baselines import doc_tables


def test_every_rendered_table_is_current():
    assert doc_tables.main(["--check"]) == 0


def test_an_unknown_table_is_an_error_and_blocks_are_rewritten():
    with pytest.raises(ValueError, match="unknown table 'nope'"):
        doc_tables.render("<!-- table: nope -->\nx\n<!-- /table -->\n", "README.md")
    stale = "a\n<!-- table: sensors-bench -->\nold numbers\n<!-- /table -->\nb\n"
    new = doc_tables.render(stale)
    assert "old numbers" not in new and new.startswith("a\n<!-- table: sensors-bench -->\n")
    assert new.endswith("<!-- /table -->\nb\n") and "| env | observation |" in new
