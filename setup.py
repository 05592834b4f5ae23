import sys
from glob import glob

from setuptools import find_packages, setup
from setuptools.command.install_scripts import install_scripts

package_name = "wmr_controller"

# Each console script, written by InstallScripts below instead of setuptools' template.
LAUNCHER = """{shebang}# `{name}` of wmr_controller: {target}
# (written by setup.py: no package-metadata lookup; started without the environment, it says
# in one line what to source).
import gc
import os
import shlex
import sys

gc.disable()  # the imports make no garbage worth a collection: ~10 % of a start's CPU
try:
{head}    from {module} import {function} as _main
except ModuleNotFoundError as _exc:
    _here = os.path.dirname(os.path.realpath(__file__))  # <install>/<pkg>/lib/<pkg>
    _root = os.path.normpath(os.path.join(_here, *[os.pardir] * 4))
    _env = os.path.join(_root, "scripts", "env.sh")
    if os.environ.get("ROS_DISTRO") or not os.path.isfile(_env):
        _what = "source " + shlex.quote(os.path.join(_root, "install", "setup.bash"))
    else:
        _what = "source " + shlex.quote(_env)
    sys.exit(f"{name}: the environment is not set ({{_exc}}): first run: {{_what}}")
except KeyboardInterrupt:  # a Ctrl-C while it imported: one line, as the tool's own
    sys.stderr.write("\\n{name}: interrupted (Ctrl-C) while starting\\n")
    sys.exit(130)
gc.enable()

if __name__ == "__main__":
{tail}"""

TAIL = "    sys.exit(_main())\n"
# a node: SIGINT/SIGTERM are caught before its imports (a background job of a script starts
# with SIGINT ignored: a Ctrl-C while it started was lost); run_node polls the request
NODE_HEAD = """\
    from wmr_controller.common.stop import catch_stop_signals

    catch_stop_signals()
"""
# a node: main returns once its node is destroyed (its DDS participant deleted) and rclpy is
# shut down; the interpreter's teardown would only free memory, 0.11 s of every node's exit
NODE_TAIL = """\
    _code = _main()
    if not isinstance(_code, int):
        sys.exit(_code)
    from wmr_controller.common.process import exit_without_teardown

    exit_without_teardown(_code)
"""


def shebang(python: str) -> str:
    """``#!python``; where the kernel cannot run that line (a space in the path, or longer than
    127 bytes) the /bin/sh trampoline that pip writes in the same case."""
    if any(c in python for c in '"$`\\\n'):
        raise SystemExit(f"setup.py: cannot write a launcher for the interpreter {python!r}")
    if " " in python or len(python.encode()) > 127:
        return f"#!/bin/sh\n'''exec' \"{python}\" \"$0\" \"$@\"\n' '''\n"
    return f"#!{python}\n"


class InstallScripts(install_scripts):
    """Console scripts that run from a path with spaces and, started without the environment,
    print one line saying what to source (not a PackageNotFoundError traceback)."""

    def _install_ep_scripts(self):
        python = getattr(self.get_finalized_command("build_scripts"), "executable", None)
        for line in self.distribution.entry_points["console_scripts"]:
            name, target = (part.strip() for part in line.split("="))
            module, function = target.split(":")
            text = LAUNCHER.format(
                shebang=shebang(python or sys.executable),
                name=name,
                target=target,
                module=module,
                function=function,
                head=NODE_HEAD if module.endswith("_node") else "",
                tail=NODE_TAIL if module.endswith("_node") else TAIL,
            )
            self.write_script(name, text)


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
        # colcon.pkg lists these hooks: install/setup.bash puts the executables on PATH
        ("share/" + package_name + "/hook", glob("hook/*")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="wmr_controller maintainers",
    maintainer_email="wmr-controller@example.com",
    description="Computed-torque path following and simulation for the Bearcat III WMR",
    license="Apache-2.0",
    cmdclass={"install_scripts": InstallScripts},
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
            "identify = wmr_controller.tools.identify:main",
            "lossy_link = wmr_controller.nodes.link_node:main",
            "replay_check = wmr_controller.tools.replay_check:main",
            "foxglove_bridge = wmr_controller.nodes.foxglove_bridge_node:main",
            "bag_reindex = wmr_controller.tools.bag_reindex:main",
            "nav_client = wmr_controller.nodes.nav_client_node:main",
        ],
    },
)
