import pytest

from naf_bench.eval.metrics import format_rate, wilson_interval


@pytest.mark.parametrize(
    "k, n, lo, hi",
    [(0, 10, 0.0, 0.2775), (10, 10, 0.7225, 1.0), (5, 10, 0.2366, 0.7634), (7, 10, 0.3968, 0.8922)],
    ids=["0of10", "10of10", "5of10", "7of10"],
)
def test_wilson_matches_reference_values(k, n, lo, hi):
    a, b = wilson_interval(k, n)
    assert a == pytest.approx(lo, abs=1e-4) and b == pytest.approx(hi, abs=1e-4)


def test_wilson_edge_cases():
    assert wilson_interval(0, 0) == (0.0, 1.0)
    with pytest.raises(ValueError):
        wilson_interval(11, 10)
    assert format_rate(7, 10) == "7/10 [0.40, 0.89]"
