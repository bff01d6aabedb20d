"""glTF 2.0 reader (``.gltf`` and ``.glb``), written by hand: nodes, animations, meshes.

``load_gltf(path)`` returns a ``GltfModel`` (a ``player.loaders.model.Model``);
``gltf_summary(model)`` describes it as a JSON-ready dict.
"""

from player.loaders.gltf.loader import GltfInfo, GltfModel, gltf_summary, load_gltf

__all__ = ["GltfInfo", "GltfModel", "gltf_summary", "load_gltf"]

from player.submodules import importing_getattr

__getattr__ = importing_getattr(__name__)
