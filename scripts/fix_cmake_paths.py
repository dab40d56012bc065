"""Repair the include paths baked into the ROS 2 wheels' exported CMake files.

The PyPI wheels of ROS 2 are built in a manylinux container whose Python lives in
/opt/python/cp3XX-cp3XX/. Their exported CMake targets (share/*/cmake/*Export.cmake)
keep that machine's Python and numpy include directories, and CMake refuses to
generate any build that imports such a target ("includes non-existent path").
This rewrites them to the venv's own include directories. It is idempotent and
touches only files under the given venv.

Usage: python fix_cmake_paths.py VENV
"""

from __future__ import annotations

import re
import sys
import sysconfig
from pathlib import Path

import numpy

FOREIGN_PYTHON = re.compile(r"/opt/python/cp3\d+-cp3\d+/include/python3\.\d+")
FOREIGN_NUMPY = re.compile(
    r"/opt/python/cp3\d+-cp3\d+/lib/python3\.\d+/site-packages/numpy/(?:_core|core)/include"
)


def main(argv: list[str]) -> int:
    if len(argv) != 2:
        print(__doc__, file=sys.stderr)
        return 2
    venv = Path(argv[1])
    python_include = sysconfig.get_paths()["include"]
    numpy_include = numpy.get_include()
    fixed = 0
    for path in sorted((venv / "share").glob("*/cmake/*.cmake")):
        text = path.read_text()
        if "/opt/python/" not in text:
            continue
        new = FOREIGN_NUMPY.sub(numpy_include, text)
        new = FOREIGN_PYTHON.sub(python_include, new)
        if new != text:
            path.write_text(new)
            fixed += 1
    print(f"fix_cmake_paths: rewrote {fixed} CMake file(s) to {python_include} and {numpy_include}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
