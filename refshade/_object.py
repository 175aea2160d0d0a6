"""What the shapes and the meshes read of a scene's object, as a Protocol
(:class:`refshade.SceneObject` is one): the scene's model validates objects against the
shapes, so the shapes must not import the model, even for their types."""

from __future__ import annotations

from typing import Any, Protocol

from .material import ColorMaterial, Material


class SceneObject(Protocol):
    """What a shape reads of a scene's object (:class:`refshade.SceneObject` is one): a
    Protocol, so that the shapes, which the scene's model validates against, need not
    import it even for their types."""

    @property
    def name(self) -> str: ...
    @property
    def material(self) -> Material: ...
    @property
    def back_material(self) -> Material: ...
    @property
    def color_material(self) -> ColorMaterial | None: ...
    @property
    def params(self) -> dict[str, Any]: ...
