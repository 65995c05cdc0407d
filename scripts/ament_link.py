"""Lay out editable ament_python packages in the venv the way colcon would.

``pip install -e`` (setuptools editable wheels) does not install a package's
``data_files``, so the ament index marker, ``package.xml`` and ``config/`` of
our ament_python packages would be missing from ``<venv>/share``. For every
package folder given that has ``resource/<pkg>``, this creates symlinks (like
``colcon build --symlink-install``; edits to config files are live):

  <venv>/share/ament_index/resource_index/packages/<pkg> -> <pkg>/resource/<pkg>
  <venv>/share/<pkg>/package.xml                         -> <pkg>/package.xml
  <venv>/share/<pkg>/{config,launch}/<file>              -> <pkg>/{config,launch}/<file>
  <venv>/lib/<pkg>/<exe>                                 -> <venv>/bin/<exe>

``config`` and ``launch`` are real directories holding one link per file:
ros2launch's search of ``share/<pkg>`` does not follow directory symlinks.

the last one for every console script of the package, so executables are
found where ``ros2 run`` looks for them. Idempotent.

Usage: <venv>/bin/python scripts/ament_link.py <pkg_dir>...
"""
import os
import sys
from importlib import metadata


def link(target: str, name: str) -> None:
    os.makedirs(os.path.dirname(name), exist_ok=True)
    if os.path.islink(name) and os.readlink(name) == target:
        return
    if os.path.islink(name) or os.path.isfile(name):
        os.unlink(name)
    elif os.path.isdir(name):
        raise SystemExit(f"ament_link: {name} is a real directory; remove it")
    os.symlink(target, name)


def link_files(src_dir: str, dst_dir: str) -> None:
    """``dst_dir`` a real directory with a link per file of ``src_dir`` (stale links removed)."""
    if os.path.islink(dst_dir):  # the directory link of earlier versions of this script
        os.unlink(dst_dir)
    if not os.path.isdir(src_dir):
        return
    os.makedirs(dst_dir, exist_ok=True)
    names = {n for n in os.listdir(src_dir) if os.path.isfile(os.path.join(src_dir, n))}
    for n in os.listdir(dst_dir):
        if n not in names and os.path.islink(os.path.join(dst_dir, n)):
            os.unlink(os.path.join(dst_dir, n))
    for n in sorted(names):
        link(os.path.join(src_dir, n), os.path.join(dst_dir, n))


def main(pkg_dirs: list[str]) -> int:
    prefix = sys.prefix
    done = []
    for pkg_dir in pkg_dirs:
        pkg_dir = os.path.abspath(pkg_dir)
        pkg = os.path.basename(pkg_dir)
        marker = os.path.join(pkg_dir, "resource", pkg)
        if not os.path.isfile(marker):
            continue
        share = os.path.join(prefix, "share", pkg)
        link(marker, os.path.join(prefix, "share", "ament_index", "resource_index", "packages", pkg))
        link(os.path.join(pkg_dir, "package.xml"), os.path.join(share, "package.xml"))
        for sub in ("config", "launch"):
            link_files(os.path.join(pkg_dir, sub), os.path.join(share, sub))
        try:
            eps = metadata.distribution(pkg).entry_points
        except metadata.PackageNotFoundError:
            eps = []
        for ep in eps:
            if ep.group == "console_scripts":
                link(os.path.join(prefix, "bin", ep.name), os.path.join(prefix, "lib", pkg, ep.name))
        done.append(pkg)
    print("    ament layout: " + (", ".join(done) if done else "none"))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
