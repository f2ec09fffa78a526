"""Scene descriptions: what a world contains, independent of MuJoCo, readable from and writable to JSON.

A scene is what a perception system would report: a table, fixed fixtures, flat regions on the
table (sink, stove), walled containers (bins, trays) and shelves, free objects (shape, size, pose,
colour, mass, friction), the robot and the cameras. Sizes are full extents in metres (a cylinder's
are its bounding box: diameter, diameter, height; a mesh's are its file's bounding box, scaled);
quaternions are (w, x, y, z) as in MuJoCo. An object's ``pos`` is the centre of its bounding box.

Object shapes: ``box`` (default), ``cylinder`` (upright, along z) and ``mesh`` (an OBJ or STL
file, relative to the scene file or absolute; MuJoCo collides it through its convex hull).
Containers and shelves are fixtures made of boxes (floor and walls; side panels, back and boards)
whose parts are named ``NAME_floor``, ``NAME_wall_{n,s,e,w}``, ``NAME_side_{l,r}``, ``NAME_back``,
``NAME_board_K``; both stand axis-aligned on the table. A drawer is a cabinet of fixed panels
(``NAME_bottom``, ``NAME_top``, ``NAME_side_{l,r}``, ``NAME_back``) and a drawer body on a slide
joint ``NAME_slide`` (``NAME_floor``, ``NAME_front``, ``NAME_wall_{l,r,b}``, ``NAME_handle``,
``NAME_post_{l,r}``).

The modules: the values a scene holds (:mod:`~kinotamp.world.scene.parts`: :class:`Box`,
:class:`Region`, :class:`Container`, :class:`Shelf`, :class:`Drawer`, :class:`SupportArea`,
:class:`Camera`), the :class:`Scene` and its file (:mod:`~kinotamp.world.scene.description`:
:func:`load_scene`), the checks of a scene file's fields (:mod:`~kinotamp.world.scene.fields`) and
of its layout (:mod:`~kinotamp.world.scene.layout`: upright, on the table, supported, no overlaps).
"""

from kinotamp.world.scene.description import GRIP_CLEARANCE as GRIP_CLEARANCE
from kinotamp.world.scene.description import Scene, load_scene
from kinotamp.world.scene.fields import SCENE_VERSION
from kinotamp.world.scene.layout import OVERLAP_TOL as OVERLAP_TOL
from kinotamp.world.scene.layout import SUPPORT_TOL as SUPPORT_TOL
from kinotamp.world.scene.parts import (
    SHAPES,
    Box,
    Camera,
    Container,
    Drawer,
    Region,
    SceneObject,
    Shelf,
    SupportArea,
    yaw_quat,
)
from kinotamp.world.scene.parts import default_cameras as default_cameras

# __all__ is the one the single module this package was had; default_cameras, which the domains'
# scene builders import from here, and the tolerances are re-exported too (the ``as`` above).
__all__ = [
    "Box",
    "SceneObject",
    "SHAPES",
    "Region",
    "Container",
    "Shelf",
    "Drawer",
    "SupportArea",
    "Camera",
    "Scene",
    "SCENE_VERSION",
    "load_scene",
    "yaw_quat",
]
