"""ament_python package lpo_planner (colcon build, or pip install on the PyPI route).

colcon installs the console scripts into lib/lpo_planner/ (setup.cfg), where `ros2 run` looks;
`pip install` puts them into the environment's bin/ instead. The data files (package.xml, the
ament index marker, config/, launch/, models/) go to share/ of the install prefix in both cases,
so ament_index_python finds the package's share directory on either route.
"""

import os
from glob import glob

from setuptools import find_packages, setup

package_name = "lpo_planner"
here = os.path.dirname(os.path.abspath(__file__))


def _files(pattern):
    """Files matching pattern (relative to this folder), as paths relative to this folder."""
    return sorted(
        os.path.relpath(path, here)
        for path in glob(os.path.join(here, pattern), recursive=True)
        if os.path.isfile(path)
    )


def _tree(folder):
    """data_files entries installing folder/** under share/lpo_planner/folder/, keeping
    subfolders."""
    by_dir = {}
    for path in _files(os.path.join(folder, "**", "*")):
        by_dir.setdefault(os.path.dirname(path), []).append(path)
    return [(os.path.join("share", package_name, d), paths) for d, paths in sorted(by_dir.items())]


data_files = [
    ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
    ("share/" + package_name, ["package.xml"]),
]
for pattern, dest in (
    ("config/*.yaml", "config"),
    ("config/training/*.yaml", "config/training"),
    ("launch/*.py", "launch"),
):
    if _files(pattern):
        data_files.append((os.path.join("share", package_name, dest), _files(pattern)))
data_files += _tree("config/scenarios") + _tree("models")

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test", "test.*"]),
    package_data={package_name: ["scenarios/problem_sets/*.npz", "scenarios/problem_sets/*.json"]},
    data_files=data_files,
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="lpo_planner maintainers",
    maintainer_email="maintainer@example.com",
    description="Constrained motion planning with latent path optimisation (ROS 2 node + CLI)",
    license="Apache-2.0",
    python_requires=">=3.11",
    extras_require={"test": ["pytest"]},
    entry_points={
        "console_scripts": [
            "lpo-planner = lpo_planner.cli:main",
            "lpo_planner_node = lpo_planner.ros.node:main",
        ],
    },
)
