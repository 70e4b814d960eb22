"""The interaction model's enums: members equal their words, wrong words fail by name."""

import pytest

from mpic.interaction.modes import ContactKind, ForceRate, contact_kind, force_rate


def test_members_are_their_words():
    assert contact_kind("geometric") is ContactKind.GEOMETRIC
    assert contact_kind(ContactKind.NONE) is ContactKind.NONE
    assert force_rate("actual") is ForceRate.ACTUAL
    assert ContactKind.THRESHOLD == "threshold" and ForceRate.DESIRED == "desired"


def test_wrong_words_name_the_choices():
    with pytest.raises(ValueError, match=r"kind: expected one of 'geometric', 'threshold', "
                                         r"'none', got 'magic'"):
        contact_kind("magic")
    with pytest.raises(ValueError, match=r"model.force_rate: expected one of 'desired', "
                                         r"'actual', got 'fast'"):
        force_rate("fast", "model.force_rate")
