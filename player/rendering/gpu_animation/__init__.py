"""Crowd animation on the GPU: a compute shader samples a clip and runs the hierarchy per instance.

``GpuClip`` packs one clip bound to one skeleton into read-only storage buffers, once: every
channel's keys and span coefficients (built from ``Track.channel.data``, the same immutable
data the CPU sampler packs) and the nodes in topological order with their rest pose.
``GpuCrowd`` plays it for N instances: per frame it writes the N clip times (the only upload)
and dispatches ``shaders/animate.comp``, which evaluates every channel (all extrapolation
modes; step, slerp, squad and cubic rotations), composes local TRS over the rest pose and
writes each mesh's instance rows (placement × world) straight into the ``GpuMesh`` instance
buffer (the world matrices too where a further pass reads them: the rows of meshes past the
storage-block limit, and skinned meshes' joint palettes in their palette texture), so the
vertex shaders draw them with no CPU copy. Most clips get that pass written out for them
(``animate_source``). ``GpuStageAnimator`` does
this for a whole ``Stage`` drawn by a ``Renderer``.

Results equal the CPU path (``Sampler`` → ``PoseBinding.world_matrices``) to float32 precision;
clip times are float64 and mapped into the key ranges in double precision (a float32 time of
one day resolves only 8 ms), as are cycle counts, overshoots and the angles they turn; the rest
is float32, so a local time within float32 rounding of a key may land on either side.

Modules: ``compute`` (running ``animate.comp`` passes), ``lanes`` (channel → lane packing),
``animate_source`` (the ANIMATE pass written out for one clip), ``gpu_clip`` (``GpuClip``),
``gpu_crowd`` (``GpuCrowd``) and ``stage_animator`` (``GpuStageAnimator``). The classes a
caller needs are exported here; the packing and dispatch details stay in their modules.
"""

from player.rendering.gpu_animation.compute import require_compute
from player.rendering.gpu_animation.gpu_clip import GpuClip
from player.rendering.gpu_animation.gpu_crowd import GpuCrowd, MeshTarget
from player.rendering.gpu_animation.stage_animator import GpuStageAnimator, gpu_ready

__all__ = ["GpuClip", "GpuCrowd", "GpuStageAnimator", "MeshTarget", "gpu_ready", "require_compute"]

from player.submodules import importing_getattr

__getattr__ = importing_getattr(__name__)
