"""Keep-outs and scenes: ellipsoids (the paper's Eq. ellcon), meshes (FCL), YAML scenes."""
from .ellipsoid import EllipsoidSet, Motion, ellipsoid_matrix
from .keepouts import Inflation, KeepOuts
from .mesh import MeshKeepOuts, MeshObstacle, RobotGeometry
from .parts import pyramid_layout
from .scene import Bounds, Goal, Pose, Scene, shipped_scenes

__all__ = ["Bounds", "EllipsoidSet", "Goal", "Inflation", "KeepOuts", "MeshKeepOuts", "MeshObstacle", "Motion",
           "Pose", "RobotGeometry", "Scene", "ellipsoid_matrix", "pyramid_layout", "shipped_scenes"]
