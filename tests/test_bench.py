"""The benchmark's interleaving (bench/interleaved.py): rounds in turn, ratios as medians of per-round ratios."""

from interleaved import interleaved, ratio


def test_cases_run_in_turn_and_ratios_are_medians_of_rounds():
    calls = []
    times = interleaved({"a": lambda: calls.append("a"), "b": lambda: calls.append("b")}, repeats=3)
    assert calls == ["a", "b", "a", "b", "a", "b"]
    assert all(len(v) == 3 and min(v) >= 0 for v in times.values())
    # a slow second round inflates both sides alike: its ratio stays 2, and the median of (2, 2, 10) is 2
    r = ratio([2.0, 20.0, 10.0], [1.0, 10.0, 1.0])
    assert r == {"median": 2.0, "low": 2.0, "high": 10.0}
