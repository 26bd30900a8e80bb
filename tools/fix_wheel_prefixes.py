#!/usr/bin/env python3
"""Point the ROS 2 wheels' CMake exports at this venv instead of the wheel builder's Python.

The ``ros-jazzy-*`` wheels are built under ``/opt/python/cp3XX-cp3XX`` and their exported
CMake targets and ament index entries still name that prefix, so ``find_package`` fails
in a venv. This rewrites, in ``<venv>/share``:

- ``/opt/python/cp3XX-cp3XX/lib/python3.X/site-packages`` -> the venv's site-packages
  (numpy headers, generated Python packages);
- ``share/ament_index/resource_index/parent_prefix_path/*`` -> the venv prefix, where the
  packages really are;
- any other ``/opt/python/cp3XX-cp3XX`` -> the interpreter's real prefix (Python headers
  and library).

Run it with the venv's interpreter. It is idempotent: a second run finds nothing to do.
"""
import re
import sys
import sysconfig
from pathlib import Path

BUILDER_PREFIX = re.compile(r'/opt/python/cp3\d+-cp3\d+')
BUILDER_SITE_PACKAGES = re.compile(r'/opt/python/cp3\d+-cp3\d+/lib/python3\.\d+/site-packages')
PARENT_PREFIX_DIR = Path('ament_index', 'resource_index', 'parent_prefix_path')


def rewrite(text: str, in_parent_prefix_index: bool) -> str:
    """Return ``text`` with every builder path replaced by its local counterpart."""
    venv_prefix = sys.prefix
    text = BUILDER_SITE_PACKAGES.sub(sysconfig.get_paths()['purelib'], text)
    return BUILDER_PREFIX.sub(venv_prefix if in_parent_prefix_index else sys.base_prefix, text)


def main() -> int:
    if sys.prefix == sys.base_prefix:
        print('fix_wheel_prefixes: run this with the venv\'s python', file=sys.stderr)
        return 2
    share = Path(sys.prefix, 'share')
    changed = 0
    for path in share.rglob('*'):
        if not path.is_file() or path.is_symlink():
            continue
        try:
            text = path.read_text()
        except (UnicodeDecodeError, OSError):
            continue
        if not BUILDER_PREFIX.search(text):
            continue
        in_index = PARENT_PREFIX_DIR in path.relative_to(share).parents
        path.write_text(rewrite(text, in_index))
        changed += 1
    print(f'fix_wheel_prefixes: rewrote {changed} file(s) under {share}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
