"""bags/regenerate.py puts a main-job run's two bags in place of the samples, keeps
the folders' READMEs and reads every message back with today's definitions."""
from __future__ import annotations

import importlib.util
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _regenerate():
    spec = importlib.util.spec_from_file_location("regenerate", ROOT / "bags" / "regenerate.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _bag(path: Path, n: int) -> None:
    """A bag of ``n`` VoltageCommands serialised with today's definitions."""
    from hasel_bringup.bag_writer import BagWriter, make_typestore

    vc = "hasel_interfaces/msg/VoltageCommand"
    store = make_typestore([vc])
    t = store.types["builtin_interfaces/msg/Time"]
    header = store.types["std_msgs/msg/Header"]
    w = BagWriter(path, {"/hasel/voltage_command": vc})
    for k in range(n):
        msg = store.types[vc](header=header(stamp=t(sec=k, nanosec=0), frame_id="hasel_rig"),
                              measurement_stamp=t(sec=k, nanosec=0), voltage_v=100.0 * k)
        w.put("/hasel/voltage_command", k * 1_000_000_000, bytes(store.serialize_cdr(msg, vc)))
    assert w.close() == {"/hasel/voltage_command": n}


def test_regenerate_from_a_run(tmp_path, capsys):
    mod = _regenerate()
    run = tmp_path / "out" / "main_20261224_120000"
    _bag(run / "open_loop", 3)
    _bag(run / "closed_loop", 5)
    bags = tmp_path / "bags"
    for folder in mod.TARGETS.values():            # the committed layout: README + an old bag
        (bags / folder).mkdir(parents=True)
        (bags / folder / "README.md").write_text("what was done\n")
        (bags / folder / "old_name.mcap").write_bytes(b"old")
    assert mod.newest_run(tmp_path / "out") == run
    assert mod.main(["--from", str(run), "--bags", str(bags)]) == 0
    out = capsys.readouterr().out
    for name, folder in mod.TARGETS.items():
        files = sorted(p.name for p in (bags / folder).iterdir())
        assert files == sorted(["README.md", "metadata.yaml", f"{name}.mcap"]), files
        assert (bags / folder / "README.md").read_text() == "what was done\n"
    assert "/hasel/voltage_command hasel_interfaces/msg/VoltageCommand (3)" in out
    assert "/hasel/voltage_command hasel_interfaces/msg/VoltageCommand (5)" in out


def test_regenerate_refuses_a_run_without_both_bags(tmp_path):
    mod = _regenerate()
    run = tmp_path / "main_20261224_120000"
    _bag(run / "open_loop", 2)
    assert mod.main(["--from", str(run), "--bags", str(tmp_path / "bags")]) == 1
    assert not (tmp_path / "bags").exists()
