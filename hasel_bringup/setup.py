"""ament_python package hasel_bringup (see package.xml)."""
from glob import glob

from setuptools import find_packages, setup

package_name = "hasel_bringup"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(include=[package_name, package_name + ".*"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/config", glob("config/*.yaml")),
        ("share/" + package_name + "/launch", glob("launch/*.launch.py") + glob("launch/*.launch.xml")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="hasel maintainers",
    maintainer_email="maintainers@users.noreply.github.com",
    description=("Process runner for hasel graph YAML descriptions, the MCAP recorder node "
                 "and the graph configurations."),
    license="Apache-2.0",
    entry_points={
        # Each node is its own executable: "<exe> = hasel_bringup.nodes.<module>:main".
        # Installed to lib/hasel_bringup on a ROS install (ros2 run hasel_bringup <exe>) and to
        # .venv/bin/<exe> by scripts/setup.sh.
        "console_scripts": [
            "hasel_recorder = hasel_bringup.nodes.recorder_node:main",
            "hasel_run = hasel_bringup.runner:main",
        ],
    },
)
