"""hasel_bringup.sequence_gaps: the recorder's loss count from DDS sequence numbers."""
from hasel_bringup.sequence_gaps import SequenceGaps


def test_gaps_after_the_first_message_are_counted():
    g = SequenceGaps(["/a", "/b"])
    for seq in (5, 6, 9, 10, 14):          # first seen 5: 7, 8, 11, 12, 13 lost
        g.see("/a", seq)
    for seq in (1, 2, 3):
        g.see("/b", seq)
    assert g.report() == {"/a": 5, "/b": 0}


def test_two_publishers_make_the_count_unknown_and_none_seq_is_ignored():
    g = SequenceGaps(["/a"])
    for seq in (1, 2, None, 3, 1, 7):
        g.see("/a", seq)
    assert g.report() == {"/a": "unknown: several publishers"}
