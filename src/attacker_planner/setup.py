"""ament_python setup for attacker_planner, used by `colcon build` and `ros2 run attacker_planner <exe>`."""

from glob import glob

from setuptools import find_packages, setup

package_name = "attacker_planner"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{package_name}"]),
        (f"share/{package_name}", ["package.xml"]),
        (f"share/{package_name}/launch", glob("launch/*.launch.py")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="swarm-infiltration maintainers",
    maintainer_email="maintainers@swarm-infiltration.invalid",
    description="Monte Carlo planner (HAS and DSS rollouts), naive potential-field planner and the planner node.",
    license="Apache-2.0",
    entry_points={"console_scripts": ["planner = attacker_planner.planner_node:main"]},
)
