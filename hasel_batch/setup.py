"""ament_python package hasel_batch (see package.xml)."""
from setuptools import find_packages, setup

package_name = "hasel_batch"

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
    entry_points={
        # Installed to lib/hasel_batch on a ROS install (ros2 run hasel_batch hasel-batch) and to
        # .venv/bin/hasel-batch by scripts/setup.sh.
        "console_scripts": [
            "hasel-batch = hasel_batch.cli:main",
        ],
    },
)
