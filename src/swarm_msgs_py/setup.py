"""ament_python setup for swarm_msgs_py; `colcon build` and `ros2 run swarm_msgs_py <exe>` use this file."""

from glob import glob

from setuptools import find_packages, setup

package_name = "swarm_msgs_py"

setup(
    name=package_name,
    version="0.1.0",
    packages=[*find_packages(exclude=["test"]), f"{package_name}.msg"],
    package_dir={f"{package_name}.msg": "msg"},
    package_data={f"{package_name}.msg": ["*.msg"], f"{package_name}.srv": ["*.srv"]},
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{package_name}"]),
        (f"share/{package_name}", ["package.xml"]),
        (f"share/{package_name}/msg", glob("msg/*.msg")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="swarm-infiltration maintainers",
    maintainer_email="maintainers@swarm-infiltration.invalid",
    description="swarm_msgs definitions, DDS types, numpy converters and the DDS node runtime",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "echo = swarm_msgs_py.echo:main",
        ],
    },
)
