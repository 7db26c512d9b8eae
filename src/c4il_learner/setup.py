"""PPO learner node, experiments and the c4il command line of C4IL."""

from setuptools import find_packages, setup

PACKAGE = "c4il_learner"

setup(
    name=PACKAGE,
    version="0.1.0",
    description="PPO learner node, experiments and the c4il command line of C4IL.",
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
            "learner_node = c4il_learner.ros.learner_node:main",
            "composed_graph = c4il_learner.ros.composed:main",
            "policy_node = c4il_learner.deployment.policy_node:main",
            "c4il = c4il_learner.cli:main",
        ],
    },
)
