"""ament_python package hasel_estimation (see package.xml)."""
from glob import glob

from setuptools import find_packages, setup

package_name = "hasel_estimation"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(include=[package_name, package_name + ".*"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/config", glob("config/*.yaml")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="hasel maintainers",
    maintainer_email="maintainers@users.noreply.github.com",
    description=("Port-Hamiltonian state estimator for a curling HASEL actuator: "
                 "rclpy-free core and the estimator node."),
    license="Apache-2.0",
    entry_points={
        # Each node is its own executable: "<exe> = hasel_estimation.nodes.<module>:main".
        # Installed to lib/hasel_estimation on a ROS install (ros2 run hasel_estimation <exe>) and to
        # .venv/bin/<exe> by scripts/setup.sh.
        "console_scripts": ["hasel_estimator = hasel_estimation.nodes:main"],
    },
)
