"""ament_python setup for swarm_models, used by `colcon build` and `ros2 run swarm_models <exe>`."""

from setuptools import find_packages, setup

package_name = "swarm_models"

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
        "HAS (ellipse abstraction with ARIMA forecasting) and DSS (waypoint and boids-parameter "
        "learning) swarm models and the model node."
    ),
    license="Apache-2.0",
    entry_points={"console_scripts": ["model = swarm_models.model_node:main"]},
)
