"""Embodiment graphs, graph matching and the correspondence reward node of C4IL."""

from setuptools import find_packages, setup

PACKAGE = "c4il_matcher"

setup(
    name=PACKAGE,
    version="0.1.0",
    description="Embodiment graphs, graph matching and the correspondence reward node of C4IL.",
    license="Apache-2.0",
    packages=find_packages(exclude=["test", "tests"]),
    package_data={PACKAGE: ["py.typed", "robots/*.urdf", "robots/*.xml"]},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + PACKAGE]),
        ("share/" + PACKAGE, ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=False,
    entry_points={
        "console_scripts": [
            "matcher_node = c4il_matcher.node.matcher_node:main",
        ],
    },
)
