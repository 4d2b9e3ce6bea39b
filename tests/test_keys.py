"""The blackboard keys: one namespace, unique, documented, and every behaviour declares only these."""

from __future__ import annotations

from flie_bt import keys
from flie_bt.behaviours import BEHAVIOURS


def test_keys_are_unique_documented_and_under_flie():
    names = [k.name for k in keys.KEYS]
    assert len(names) == len(set(names))
    for k in keys.KEYS:
        assert k.name.startswith("/flie/") and "." not in k.name  # py_trees reads dots as attributes
        assert k.doc and k.type
        assert keys.BY_NAME[k.name] is k


def test_short_and_absolute_names():
    assert keys.absolute("pose") == "/flie/pose" == keys.POSE.name
    assert keys.absolute("/other/pose") == "/other/pose"
    assert keys.POSE.short == "pose" and keys.FRAME_REQUEST.short == "frame/request"


def test_behaviours_use_declared_keys_only():
    declared = set(keys.BY_NAME)
    for cls in BEHAVIOURS.values():
        for k in (*cls.READS, *cls.WRITES):
            assert k.name in declared, (cls.__name__, k.name)


def test_markdown_table_lists_every_key():
    table = keys.markdown_table()
    assert all(f"`{k.name}`" in table for k in keys.KEYS)


def test_the_reference_page_shows_the_current_keys():
    from pathlib import Path

    page = (Path(__file__).resolve().parents[1] / "docs" / "behaviours.md").read_text()
    assert keys.markdown_table() in page, "docs/behaviours.md: the keys table is stale"
