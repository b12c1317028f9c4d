# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""ament_python package definition for deepc_ros.

Console scripts land in ``lib/deepc_ros`` under colcon (see setup.cfg) so that
``ros2 run deepc_ros <name>`` finds them, and in ``.venv/bin`` under pip.
"""
from glob import glob

from setuptools import find_packages, setup

PACKAGE = "deepc_ros"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["tests", "bench", "tools", "tools.*"]),
    # the nodes' Fast DDS profile (deepc_ros.nodes.common.DDS_PROFILE)
    package_data={PACKAGE: ["nodes/fastdds_profile.xml"]},
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml", "LICENSE"]),
        (f"share/{PACKAGE}/config", glob("config/*.yaml")),
        (f"share/{PACKAGE}/config/foxglove", glob("config/foxglove/*.json")),
    ],
    install_requires=["setuptools"],
    # `colcon test` runs tests/ with pytest only where the package names it as a test dependency
    extras_require={"test": ["pytest"]},
    zip_safe=True,
    maintainer="deepc_ros developers",
    maintainer_email="deepc-ros@example.org",
    description="Data-driven predictive control of buildings (ARX-MPC, OP/BL/IV DeePC) "
                "with ROS 2 nodes",
    license="BSD-3-Clause",
    python_requires=">=3.10",
    entry_points={
        "console_scripts": [
            "deepc-ros = deepc_ros.cli:main",
            "plant_node = deepc_ros.nodes.plant_node:main",
            "controller_node = deepc_ros.nodes.controller_node:main",
            "recorder_node = deepc_ros.nodes.recorder_node:main",
            "set_method = deepc_ros.nodes.set_method:main",
            "replay_node = deepc_ros.nodes.replay_node:main",
            "zones_node = deepc_ros.nodes.zones_node:main",
            "building_node = deepc_ros.nodes.building_node:main",
            "zone_controller_node = deepc_ros.nodes.zone_controller_node:main",
        ],
    },
)
