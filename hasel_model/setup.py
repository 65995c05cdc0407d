"""ament_python package hasel_model (see package.xml); pure Python, no rclpy."""
from setuptools import find_packages, setup

package_name = "hasel_model"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(include=[package_name, package_name + ".*"]),
    package_data={package_name: ['data/*.yaml']},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="hasel maintainers",
    maintainer_email="maintainers@users.noreply.github.com",
    description=('Port-Hamiltonian model of HASEL actuators (curling chain of Cisneros et al., '
                 'IFAC 2024): parameters, geometry, Hamiltonian, structure, equilibria, '
                 'integrators, compiled fast path; pure numpy/scipy.'),
    license="Apache-2.0",
)
