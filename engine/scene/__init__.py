"""Scene building: a case spec becomes particles, ghost walls and boundary zones."""

from engine.scene.build import Scene, build_scene  # noqa: F401
