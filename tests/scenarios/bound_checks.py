"""The one assertion of an acceptance bound on a closed-loop run, shared by the paper's and the
other arms' bound tests."""

import pytest


def assert_bound(result) -> None:
    """A bound without a known cause must be met. A known-unmet one is a strict xfail: it must
    still be unmet (else remove its cause) and within its ceiling (it may not get worse)."""
    bound = result.bound
    if bound.known_cause is not None:
        assert result.value is not None and result.value <= bound.ceiling, (
            f"{bound.scenario}: {bound.text}: known unmet, and now worse than its ceiling "
            f"{bound.ceiling:g}: measured {result.value!r}")
        assert result.status != "met", "now met: remove its known_cause in mpic.scenarios.bounds"
        pytest.xfail(f"known unmet ({bound.known_cause}); measured {result.value!r}")
    assert result.status == "met", f"{bound.scenario}: {bound.text}: measured {result.value!r}"
