"""The committed sample bags (bags/) decode with today's message definitions (issue 27).

The recipe is bags/README.md's own (its first ``python`` block, executed here): every
message of every topic of every bag under bags/ must deserialise with the typestore of
today's ``.msg`` files, and each topic's type hash in ``metadata.yaml`` must equal
today's (what ``ros2 bag play`` checks). A bag recorded before a ``.msg`` change fails
both until it is regenerated (``bags/regenerate.py``).
"""
from __future__ import annotations

import re
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
BAGS = sorted(p.parent for p in (ROOT / "bags").glob("*/metadata.yaml"))


def _recipe() -> dict:
    text = (ROOT / "bags" / "README.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    assert blocks, "bags/README.md has no python recipe"
    code = blocks[0].split("\nfor topic, t_ns, msg in read_bag(")[0]   # the definitions only
    ns: dict = {}
    exec(compile(code, "bags/README.md", "exec"), ns)
    return ns


def _metadata(bag: Path) -> dict:
    info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    return {t["topic_metadata"]["name"]: t for t in info["topics_with_message_count"]}


def test_there_are_sample_bags():
    assert [b.name for b in BAGS] == ["sim_fig7_closed_loop", "sim_open_loop_identification"]


@pytest.mark.parametrize("bag", BAGS, ids=lambda p: p.name)
def test_every_message_decodes_with_todays_definitions(bag):
    from rosbags.serde import SerdeError

    read_bag = _recipe()["read_bag"]
    meta = _metadata(bag)
    counts: dict = {}
    failed = None
    try:
        for topic, _, msg in read_bag(bag):
            counts[topic] = counts.get(topic, 0) + 1
            assert msg is not None
    except SerdeError as exc:
        failed = f"{exc} (after {counts})"
    assert failed is None, f"{bag.name}: {failed}; regenerate the bags (bags/README.md)"
    assert counts == {t: m["message_count"] for t, m in meta.items() if m["message_count"]}


@pytest.mark.parametrize("bag", BAGS, ids=lambda p: p.name)
def test_type_hashes_are_todays(bag):
    from hasel_bringup.bag_writer import make_typestore

    meta = _metadata(bag)
    store = make_typestore({m["topic_metadata"]["type"] for m in meta.values()})
    wrong = {t: m["topic_metadata"]["type"] for t, m in meta.items()
             if m["topic_metadata"]["type_description_hash"]
             != store.hash_rihs01(m["topic_metadata"]["type"])}
    assert wrong == {}, f"{bag.name}: recorded with older definitions of {wrong}; regenerate the bags"
