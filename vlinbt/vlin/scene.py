"""What the interpreter is told about the world: the scene description.

Built by the executor from perception estimates (``PerceptionView``) and the scenario file (arms and
which places each can reach), or from a scenario's initial layout for ``python -m vlinbt.plan``. It holds
symbols and coarse facts only; poses are kept for the language model's benefit, never for planning.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from vlinbt.catalogue import Catalogue, builtin_catalogue

__all__ = ["SceneObject", "SceneDescription", "OBJECT_KINDS"]

# PDDL type of each kind of object the office knows.
OBJECT_KINDS = ("item", "surface", "drawer", "box")


@dataclass
class SceneObject:
    """One named thing in the scene.

    name:      the symbol, equal to the simulator body name ("mouse", "drawer_left", "mouse_pad").
    cls:       catalogue class ("mouse", "remote", "box", "mouse_pad", "drawer", "desk").
    kind:      PDDL type, one of OBJECT_KINDS.
    visible:   a camera sees it now (items hidden in closed drawers are not visible).
    position:  estimated world position (m) when known.
    is_open:   drawers only: perceived open (True) or closed (False).
    on:        the surface an item rests on, when perceived ("desk", "mouse_pad").
    inside:    the container (drawer or box) an item is perceived in.
    """

    name: str
    cls: str
    kind: str
    visible: bool = True
    position: tuple[float, float, float] | None = None
    is_open: bool | None = None
    on: str | None = None
    inside: str | None = None


@dataclass
class SceneDescription:
    """Everything the interpreter may use to write :objects and :init.

    arms:           arm names ("left", "right").
    objects:        every object the scene is known to hold, visible or not. An item whose place is
                    unknown has visible=False and on=inside=None.
    reach:          arm -> names of the places (surfaces, drawers, box) that arm can reach.
    holding:        arm -> item it holds, or None.
    checked_empty:  drawers already opened and seen not to contain the sought item(s) (learned facts).
    notes:          learned facts in words, for the language model ("drawer_left checked, empty").
    catalogue:      the object classes of the scenario (their words name them in an instruction).
    arm_bases:      arm -> its base's world (x, y), when known: a plan's arms are assigned so that each
                    works nearer its base (``vlinbt.vlin.arm_assignment``).
    """

    arms: list[str]
    objects: list[SceneObject]
    reach: dict[str, list[str]]
    holding: dict[str, str | None] = field(default_factory=dict)
    checked_empty: set[str] = field(default_factory=set)
    notes: list[str] = field(default_factory=list)
    catalogue: Catalogue = field(default_factory=builtin_catalogue, repr=False)
    arm_bases: dict[str, tuple[float, float]] = field(default_factory=dict)

    def get(self, name: str) -> SceneObject | None:
        return next((o for o in self.objects if o.name == name), None)

    def of_kind(self, kind: str) -> list[SceneObject]:
        return [o for o in self.objects if o.kind == kind]
