"""ament_python package hasel_ros (see package.xml)."""
from setuptools import find_packages, setup

package_name = "hasel_ros"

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
    description=("The hasel graph's one contract: names, QoS, stamps, parameter tables, "
                 "start-up/spin and the raw-CDR readers."),
    license="Apache-2.0",
)
