"""ament_python setup for swarm_sim, used by `colcon build` and `ros2 run swarm_sim <exe>`."""

from setuptools import find_packages, setup

package_name = "swarm_sim"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{package_name}"]),
        (f"share/{package_name}", ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="swarm-infiltration maintainers",
    maintainer_email="maintainers@swarm-infiltration.invalid",
    description=(
        "World model of the swarm infiltration game (boids defenders, attacker kinematics, rules, "
        "scenarios) and the simulator node."
    ),
    license="Apache-2.0",
    entry_points={"console_scripts": ["simulator = swarm_sim.simulator_node:main"]},
)
