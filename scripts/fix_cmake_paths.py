"""Repoint the ROS wheels' exported CMake files at this venv's own include dirs.

The ``ros-*`` wheels ship CMake export files under ``<venv>/share/*/cmake/``
that hard-code the include directories of the machine the wheels were built
on (``/opt/python/cp311-cp311/include/python3.11`` and that machine's numpy
include directory).  CMake then refuses imported targets such as
``std_msgs::std_msgs__rosidl_generator_py`` because those paths do not exist.
This rewrites them to ``sysconfig.get_paths()['include']`` and
``numpy.get_include()`` of the running interpreter.  Idempotent.

Run with the venv's python:  .venv/bin/python scripts/fix_cmake_paths.py
"""
import glob
import os
import re
import sys
import sysconfig

import numpy

PY_INCLUDE = sysconfig.get_paths()["include"]
NP_INCLUDE = numpy.get_include()

# Wheel build machine paths (manylinux layout), any CPython version.
NUMPY_RE = re.compile(
    r"/opt/python/cp3\d+-cp3\d+t?/lib/python3\.\d+t?/site-packages/numpy/(?:_core|core)/include")
PYINC_RE = re.compile(r"/opt/python/cp3\d+-cp3\d+t?/include/python3\.\d+t?")


def main() -> int:
    if not os.path.isfile(os.path.join(PY_INCLUDE, "Python.h")):
        print(f"fix_cmake_paths: {PY_INCLUDE}/Python.h not found; install the Python 3.11 "
              "development headers (e.g. apt-get install python3.11-dev)", file=sys.stderr)
        return 1
    prefix = sys.prefix
    changed = 0
    for path in glob.glob(os.path.join(prefix, "share", "*", "cmake", "*.cmake")):
        with open(path, encoding="utf-8") as f:
            text = f.read()
        if "/opt/python/" not in text:
            continue
        new = NUMPY_RE.sub(NP_INCLUDE, text)  # numpy first: it contains the python prefix
        new = PYINC_RE.sub(PY_INCLUDE, new)
        if new != text:
            with open(path, "w", encoding="utf-8") as f:
                f.write(new)
            changed += 1
    left = [p for p in glob.glob(os.path.join(prefix, "share", "*", "cmake", "*.cmake"))
            if "/opt/python/" in open(p, encoding="utf-8").read()]
    print(f"fix_cmake_paths: rewrote {changed} file(s); python include {PY_INCLUDE}; "
          f"numpy include {NP_INCLUDE}")
    if left:
        print("fix_cmake_paths: wheel build paths still present in:\n  " + "\n  ".join(left), file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
