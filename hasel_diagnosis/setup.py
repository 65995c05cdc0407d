"""ament_python package hasel_diagnosis (see package.xml); pure Python, no rclpy."""
from setuptools import find_packages, setup

package_name = "hasel_diagnosis"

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
    description=('HASEL residual diagnostics, candidate-cause catalogue and ranking; pure Python, '
                 'no rclpy.'),
    license="Apache-2.0",
    entry_points={
        # A command-line tool, not a node: installed to bin/ (on PATH once the
        # workspace is sourced), like colcon's default for scripts.
        "console_scripts": [
            "hasel-diagnose = hasel_diagnosis.cli:main",
        ],
    },
)
