"""The findings' "known repair" column: the first shipped repair whose committed report decides a refuted row."""

from __future__ import annotations

from provesafe.report.findings import _repair_text
from provesafe.report.verdicts import Row


def _row(oid: str, verdict: str) -> Row:
    return Row("prove", oid, "a claim", {}, verdict, "why")


def _doc(name: str, verdicts: dict[str, str]) -> dict[str, object]:
    return {"id": name, "description": f"{name} changes",
            "verdicts": [{"id": k, "verdict": v} for k, v in verdicts.items()]}


ROWS = [_row("thm1.min-gap", "refuted"), _row("thm2.d1-min-gap", "refuted"), _row("thm3.ds-min-gap", "proved")]


def test_the_first_repair_that_decides_a_row_is_named_with_what_it_leaves() -> None:
    weak = _doc("weak", {"thm1.min-gap": "refuted", "thm2.d1-min-gap": "refuted"})
    strong = _doc("strong", {"thm1.min-gap": "proved", "thm2.d1-min-gap": "refuted"})
    text = _repair_text("min-gap", ROWS, [weak, strong])
    assert text.startswith("`strong` (strong changes): its committed report proves `thm1.min-gap`")
    assert text.endswith("still refuted there: `thm2.d1-min-gap`")


def test_no_repair_that_decides_a_row_says_none_known_for_each() -> None:
    a = _doc("a", {"thm1.min-gap": "refuted"})
    b = _doc("b", {"thm2.d1-min-gap": "refuted"})
    assert ("none known: `a` does not fix it (still refuted there: thm1.min-gap); "
            "`b` does not fix it (still refuted there: thm2.d1-min-gap)") == _repair_text("min-gap", ROWS, [a, b])


def test_nothing_refuted_or_no_repair_gives_no_text() -> None:
    assert "" == _repair_text("min-gap", [_row("thm1.min-gap", "proved")], [_doc("a", {"thm1.min-gap": "proved"})])
    assert "" == _repair_text("min-gap", ROWS, [])
