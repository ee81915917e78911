"""The simulated scene: hand, one object, table and tracker camera, with ids resolved by name."""

from hoic.scene.build import Scene, build_scene, build_scene_spec
from hoic.scene.index import SceneIndex
from hoic.scene.state import HandObjectState, frame_state, read_state, set_state

__all__ = [
    "HandObjectState",
    "Scene",
    "SceneIndex",
    "build_scene",
    "build_scene_spec",
    "frame_state",
    "read_state",
    "set_state",
]
