from glob import glob

from setuptools import find_packages, setup

package_name = "wmr_controller"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(include=["wmr_controller", "wmr_controller.*", "wmr_sim", "wmr_sim.*"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        (
            "share/" + package_name + "/config",
            glob("config/*.yaml") + glob("config/*.json") + glob("config/*.xml"),
        ),
        ("share/" + package_name + "/config/paper", glob("config/paper/*.yaml")),
        ("share/" + package_name + "/config/controllers", glob("config/controllers/*.yaml")),
        ("share/" + package_name + "/config/tuned", glob("config/tuned/*.yaml")),
        ("share/" + package_name + "/config/sweeps", glob("config/sweeps/*.yaml")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="wmr_controller maintainers",
    maintainer_email="wmr-controller@example.com",
    description="Computed-torque path following and simulation for the Bearcat III WMR",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "experiment = wmr_controller.tools.experiment:main",
            "tune = wmr_controller.tools.tune:main",
            "path_publisher = wmr_controller.nodes.path_publisher_node:main",
            "ct_controller = wmr_controller.nodes.controller_node:main",
            "sweep = wmr_controller.tools.sweep:main",
            "plant_sim = wmr_sim.plant_node:main",
            "recorder = wmr_controller.nodes.recorder_node:main",
            "player = wmr_controller.nodes.player_node:main",
            "bag_report = wmr_controller.tools.bag_report:main",
            "link = wmr_controller.nodes.link_node:main",
            "replay_check = wmr_controller.tools.replay_check:main",
            "foxglove_bridge = wmr_controller.nodes.foxglove_bridge_node:main",
            "bag_reindex = wmr_controller.tools.bag_reindex:main",
        ],
    },
)
