"""Regenerate the committed sample bags from a run of the main job, in one step.

    .venv/bin/python bags/regenerate.py                        # runs bash scripts/main.sh first
    .venv/bin/python bags/regenerate.py -- --seed 2            # arguments for the main job
    .venv/bin/python bags/regenerate.py --from out/main_20261224_130000   # an existing run

The main job (``bash scripts/main.sh``, ``python -m hasel_bringup.main_job``) writes its
two bags to ``out/main_<date>_<time>/open_loop/`` and ``.../closed_loop/`` (its
``--out`` folder, ``out/`` by default). This script takes the newest such run (or the
one of ``--from``), replaces the bag files (``metadata.yaml`` and the ``.mcap``) of
``bags/sim_open_loop_identification/`` and ``bags/sim_fig7_closed_loop/`` with them,
keeps each folder's README.md, reads every message of every topic back with today's
``.msg`` definitions (the recipe of bags/README.md) and prints each bag's topics,
message counts and duration -- the numbers the folder READMEs quote, which must then be
brought up to date by hand (their "What happened" describes the run).

Exit status: 0 done; 1 no run with both bags, or a bag does not decode; 2 the main job
failed in a graph run (its exit status 2; 1 -- identification or band -- still has bags).
"""
from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BAGS = ROOT / "bags"
# the main job's bag name -> the committed sample folder
TARGETS = {"open_loop": "sim_open_loop_identification", "closed_loop": "sim_fig7_closed_loop"}


def newest_run(out_dir: Path) -> Path | None:
    """The newest ``main_*`` folder of ``out_dir`` that holds both bags."""
    runs = sorted((p for p in out_dir.glob("main_*") if p.is_dir()
                   and all((p / b / "metadata.yaml").is_file() for b in TARGETS)),
                  key=lambda p: p.name)
    return runs[-1] if runs else None


def replace_bag(src: Path, dst: Path) -> None:
    """The bag files of ``src`` in place of those of ``dst`` (other files of ``dst`` kept)."""
    dst.mkdir(parents=True, exist_ok=True)
    for old in [*dst.glob("*.mcap"), dst / "metadata.yaml"]:
        old.unlink(missing_ok=True)
    for f in src.iterdir():
        if f.is_file() and (f.suffix == ".mcap" or f.name == "metadata.yaml"):
            shutil.copy2(f, dst / f.name)


def summary(bag: Path) -> list[str]:
    """Every message of ``bag`` decoded with today's definitions; one line per topic."""
    from rosbags.rosbag2 import Reader

    from hasel_bringup.bag_writer import make_typestore

    counts: dict[str, int] = {}
    with Reader(bag) as reader:
        store = make_typestore([c.msgtype for c in reader.connections])
        types = {c.topic: c.msgtype for c in reader.connections}
        for conn, _, raw in reader.messages():
            store.deserialize_cdr(raw, conn.msgtype)
            counts[conn.topic] = counts.get(conn.topic, 0) + 1
        duration_s = reader.duration * 1e-9
    return [f"{bag.name}: {duration_s:.3f} s"] + [
        f"  {t} {types[t]} ({counts.get(t, 0)})" for t in sorted(types)]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--from", dest="run", type=Path, default=None,
                    help="an existing out/main_<time> folder (default: run the main job)")
    ap.add_argument("--out", type=Path, default=ROOT / "out", help="the main job's --out folder")
    ap.add_argument("--bags", type=Path, default=BAGS, help="the sample bags' folder (default bags/)")
    ap.add_argument("main_args", nargs="*", help="arguments for the main job (after --)")
    args = ap.parse_args(argv)
    run = args.run
    if run is None:
        before = newest_run(args.out)
        cmd = ["bash", str(ROOT / "scripts" / "main.sh"), "--out", str(args.out), *args.main_args]
        print("==> " + " ".join(cmd), flush=True)
        rc = subprocess.call(cmd, cwd=ROOT)
        if rc == 2:
            print(f"regenerate: the main job failed in a graph run (exit {rc}); bags unchanged")
            return 2
        run = newest_run(args.out)
        if run is None or run == before:
            print(f"regenerate: the main job (exit {rc}) left no new run with both bags in {args.out}")
            return 1
    elif not all((run / b / "metadata.yaml").is_file() for b in TARGETS):
        print(f"regenerate: {run} does not hold both bags ({', '.join(TARGETS)})")
        return 1
    for name, folder in TARGETS.items():
        replace_bag(run / name, args.bags / folder)
        print(f"{run / name} -> bags/{folder}/")
    try:
        for folder in TARGETS.values():
            print("\n".join(summary(args.bags / folder)))
    except Exception as exc:   # a bag that does not decode with today's types
        print(f"regenerate: a bag does not decode with today's definitions: {exc!r}")
        return 1
    print("bags replaced; bring the counts and the narrative of bags/*/README.md up to date, then "
          "run tests/test_sample_bags.py")
    return 0


if __name__ == "__main__":
    sys.exit(main())
