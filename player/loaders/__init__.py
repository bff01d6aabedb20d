"""Reading and writing files: the ``player.clip`` JSON clip format."""

from player.submodules import importing_getattr

__getattr__ = importing_getattr(__name__)
