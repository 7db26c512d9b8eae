"""MuJoCo simulator node, demonstration recorder and bag player of C4IL."""

from setuptools import find_packages, setup

PACKAGE = "c4il_sim"

setup(
    name=PACKAGE,
    version="0.1.0",
    description="MuJoCo simulator node, demonstration recorder and bag player of C4IL.",
    license="Apache-2.0",
    packages=find_packages(exclude=["test", "tests"]),
    package_data={PACKAGE: ["py.typed"]},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + PACKAGE]),
        ("share/" + PACKAGE, ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=False,
    entry_points={
        "console_scripts": [
            "sim_node = c4il_sim.nodes.sim_node:main",
            "bag_player = c4il_sim.nodes.bag_player_node:main",
            "recorder_node = c4il_sim.nodes.recorder_node:main",
        ],
    },
)
