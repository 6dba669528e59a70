"""The text helpers that every report and the command line print through."""

from swarmtrack.tables import counted, fixed, markdown_table


def test_fixed_never_prints_minus_zero():
    assert fixed(-0.0004, 3) == "0.000"
    assert fixed(-0.0006, 3) == "-0.001"
    assert fixed(2.5, 0) == "2"  # Python rounds half to even, as f-strings do
    assert fixed(12.345, 1) == "12.3"


def test_counted_is_plural_unless_one():
    assert [counted(k, "worker") for k in (0, 1, 2)] == ["0 workers", "1 worker", "2 workers"]
    assert counted(1234, "run") == "1,234 runs"


def test_markdown_table_aligns_numbers_right_only_when_asked():
    assert markdown_table(["a", "b"], [[1, "x"]]) == "| a | b |\n|---|---|\n| 1 | x |"
    assert markdown_table(["a"], [[1]], numbers_right=True).splitlines()[1] == "|---:|"
