from glob import glob

from setuptools import find_packages, setup

package_name = "tracked_ems"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(include=["tracked_ems", "tracked_ems.*"]),
    package_data={"tracked_ems": ["data/*/*"]},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/config", glob("config/*.yaml")),
        ("share/" + package_name + "/config/sros2", glob("config/sros2/*.xml")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="tracked_ems developers",
    maintainer_email="dev@tracked-ems.invalid",
    description="Energy management for a series-hybrid unmanned tracked vehicle",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "tracked-ems = tracked_ems.cli:main",
            "bag_recorder = tracked_ems.ros.nodes.bag_recorder_node:main",
            "bag_player = tracked_ems.ros.nodes.bag_player_node:main",
            "speed_planner = tracked_ems.ros.nodes.speed_planner_node:main",
            "velocity_predictor = tracked_ems.ros.nodes.velocity_predictor_node:main",
            "ems = tracked_ems.ros.nodes.ems_node:main",
            "plant_sim = tracked_ems.ros.nodes.plant_sim_node:main",
            "energy_planner = tracked_ems.ros.nodes.energy_planner_node:main",
            "ems_stack = tracked_ems.ros.nodes.ems_stack:main",
            "lifecycle_manager = tracked_ems.ros.lifecycle_manager:main",
        ],
    },
)
