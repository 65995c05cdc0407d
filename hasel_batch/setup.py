"""ament_python package hasel_batch (see package.xml).

``hasel-batch`` is a command-line tool, not a node: ``colcon build`` installs it to
``bin/`` (on ``PATH`` once the workspace is sourced, like ``hasel-identify``) and, for
``ros2 run hasel_batch hasel-batch``, the same script to ``lib/hasel_batch/`` too
(:class:`InstallScriptsBinAndLib`; docs/ros.md, "Build").
"""
import shutil
from pathlib import Path

from setuptools import find_packages, setup
from setuptools.command.install_scripts import install_scripts

package_name = "hasel_batch"


class InstallScriptsBinAndLib(install_scripts):
    """The console scripts into ``<prefix>/bin`` (setuptools' default), then a copy of
    each into ``<prefix>/lib/hasel_batch``, where ``ros2 run`` looks; both are recorded
    (colcon's install log)."""

    def run(self):
        super().run()
        lib = Path(self.install_dir).parent / "lib" / package_name
        lib.mkdir(parents=True, exist_ok=True)
        for script in list(self.outfiles):
            target = lib / Path(script).name
            shutil.copy2(script, target)
            self.outfiles.append(str(target))


setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(include=[package_name, package_name + ".*"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="hasel maintainers",
    maintainer_email="maintainers@users.noreply.github.com",
    description=("Batch identification and diagnosis of an archive of HASEL records on Dask "
                 "(LocalCluster by default, an existing cluster by address)."),
    license="Apache-2.0",
    cmdclass={"install_scripts": InstallScriptsBinAndLib},
    entry_points={
        # bin/hasel-batch and lib/hasel_batch/hasel-batch on a ROS install (colcon build);
        # .venv/bin/hasel-batch (and its link in .venv/lib/hasel_batch) by scripts/setup.sh.
        "console_scripts": [
            "hasel-batch = hasel_batch.cli:main",
        ],
    },
)
