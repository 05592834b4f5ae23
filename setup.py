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
        ("share/" + package_name + "/config", glob("config/*.yaml") + glob("config/*.json")),
        ("share/" + package_name + "/config/paper", glob("config/paper/*.yaml")),
        ("share/" + package_name + "/config/controllers", glob("config/controllers/*.yaml")),
        ("share/" + package_name + "/config/tuned", glob("config/tuned/*.yaml")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="wmr_controller maintainers",
    maintainer_email="wmr-controller@example.com",
    description="Computed-torque path following and simulation for the Bearcat III WMR",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "experiment = wmr_controller.experiment:main",
            "tune = wmr_controller.tune:main",
            "path_publisher = wmr_controller.path_publisher_node:main",
            "ct_controller = wmr_controller.controller_node:main",
            "plant_sim = wmr_sim.plant_node:main",
            "recorder = wmr_controller.recording.recorder_node:main",
            "player = wmr_controller.recording.player_node:main",
            "bag_report = wmr_controller.bag_report:main",
            "link = wmr_controller.link_node:main",
            "replay_check = wmr_controller.replay_check:main",
            "bag_reindex = wmr_controller.tools.bag_reindex:main",
        ],
    },
)
