"""The level editor behind ``liquidplay edit``: a headless document model and a pygame front end.

:mod:`liquidplay.editor.document` holds the level's JSON with undo/redo, validation and atomic
saving (no pygame); :mod:`liquidplay.editor.app` is the window (the ``play`` extra).
"""

from liquidplay.editor.document import LevelDocument, new_level

__all__ = ["LevelDocument", "new_level"]
