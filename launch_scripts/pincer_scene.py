"""config/scene.yaml's shared values (board plane and pose, board colour, jaw opening) for Pincer's scripts
and tests: the same one source the simulator and the Rust nodes read."""
import os

import yaml

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), ".."))

with open(os.path.join(ROOT, "config", "scene.yaml")) as _f:
    SCENE = yaml.safe_load(_f)["/**"]["ros__parameters"]
