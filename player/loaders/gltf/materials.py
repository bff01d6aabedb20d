"""glTF materials as the renderer needs them: base colour, emission, textures, alpha, sidedness.

Absent fields take the glTF 2.0 defaults (§5.19): alphaMode ``OPAQUE``, alphaCutoff 0.5,
doubleSided false, base colour factor (1, 1, 1, 1), emissive factor (0, 0, 0). Each texture's
sampler is its texture's: wrapS/wrapT default to REPEAT (10497), an undefined
magFilter/minFilter stays None (the renderer picks). Unknown enum values raise, naming the field
(``samplers[0].wrapS``). Images are decoded once each with Pillow to RGBA uint8, rows top first;
``Textures(document, decode=False)`` reads only their headers (for summaries). A texture's
``KHR_texture_transform`` becomes an affine map of its UVs (``texture_transform``), for the base
colour and the emissive texture alike; ``KHR_materials_emissive_strength`` scales the emissive
factor (``Material.emissive`` is their product, linear RGB).
"""

from __future__ import annotations

import io
import math
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, TypeVar

import numpy as np

from player.animation.validation import FLOAT32_MAX
from player.errors import GltfFormatError
from player.loaders.gltf.accessors import buffer_view_range
from player.loaders.gltf.container import GltfDocument, JsonObject, decode_data_uri, describe
from player.loaders.pixels import rgba_pixels

#: Largest encoded image (bufferView, data URI, external file) decoded; checked before decoding
#: (and before reading or base64-decoding it). Decoded pixels are bounded by Pillow's bomb check.
MAX_IMAGE_BYTES = 128 << 20
#: Pixels all of a file's decoded images may have together (1 GiB as RGBA): Pillow's own limit
#: is per image, and 25 small PNGs of 9000 × 9000 grey decoded to 8 GiB.
MAX_IMAGE_PIXELS = 1 << 28
#: Image formats Pillow may decode (glTF core: PNG and JPEG; WebP through EXT_texture_webp).
IMAGE_FORMATS = ("PNG", "JPEG", "WEBP")
ALPHA_MODES = ("OPAQUE", "MASK", "BLEND")
NEAREST, LINEAR = 9728, 9729
NEAREST_MIPMAP_NEAREST, LINEAR_MIPMAP_NEAREST, NEAREST_MIPMAP_LINEAR, LINEAR_MIPMAP_LINEAR = range(9984, 9988)
CLAMP_TO_EDGE, MIRRORED_REPEAT, REPEAT = 33071, 33648, 10497
MAG_FILTERS = {NEAREST: "NEAREST", LINEAR: "LINEAR"}
MIN_FILTERS = {
    **MAG_FILTERS,
    NEAREST_MIPMAP_NEAREST: "NEAREST_MIPMAP_NEAREST",
    LINEAR_MIPMAP_NEAREST: "LINEAR_MIPMAP_NEAREST",
    NEAREST_MIPMAP_LINEAR: "NEAREST_MIPMAP_LINEAR",
    LINEAR_MIPMAP_LINEAR: "LINEAR_MIPMAP_LINEAR",
}
WRAP_MODES = {CLAMP_TO_EDGE: "CLAMP_TO_EDGE", MIRRORED_REPEAT: "MIRRORED_REPEAT", REPEAT: "REPEAT"}
#: The extension whose ``emissiveStrength`` multiplies ``emissiveFactor``.
EMISSIVE_STRENGTH = "KHR_materials_emissive_strength"
T = TypeVar("T")


@dataclass(frozen=True, eq=False)
class TextureInfo:
    """One textureInfo of a material (its image, UV set, sampler and KHR_texture_transform)."""

    #: The decoded (H, W, 4) uint8 RGBA image; None when the texture names no ``source``.
    image: np.ndarray | None
    uv_set: int = 0
    wrap: tuple[int, int] = (REPEAT, REPEAT)
    filter: tuple[int | None, int | None] = (None, None)
    #: Its KHR_texture_transform as a 2 × 3 affine map of the UVs (rows: u', v'), and where it
    #: was given; None without one (or for the identity).
    uv_transform: np.ndarray | None = None
    uv_transform_at: str = ""
    #: Where the textureInfo is (``materials[0].emissiveTexture``), for errors that name it.
    location: str = ""

    def reads_like(self, other: TextureInfo | Material) -> bool:
        """True when this texture reads the same UVs as ``other`` (same set, same transform)."""
        mine, theirs = self.uv_transform, other.uv_transform
        same = mine is theirs or (mine is not None and theirs is not None and np.array_equal(mine, theirs))
        return self.uv_set == other.uv_set and same


@dataclass(frozen=True, eq=False)
class Material:
    """What one primitive's material means for drawing (the ``MeshData`` material fields)."""

    base_color: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0)
    texture: np.ndarray | None = None
    uv_set: int = 0
    alpha_mode: str = "OPAQUE"
    alpha_cutoff: float = 0.5
    double_sided: bool = False
    texture_wrap: tuple[int, int] = (REPEAT, REPEAT)
    texture_filter: tuple[int | None, int | None] = (None, None)
    #: The base colour texture's KHR_texture_transform as a 2 × 3 affine map of the UVs (rows:
    #: u', v'), and where it was given; None without one (or for the identity).
    uv_transform: np.ndarray | None = None
    uv_transform_at: str = ""
    #: Emitted light, linear RGB: ``emissiveFactor`` × ``emissiveStrength`` (each channel >= 0,
    #: above 1 only through the strength); added after lighting, which does not reach it.
    emissive: tuple[float, float, float] = (0.0, 0.0, 0.0)
    #: The ``emissiveTexture`` (sRGB-encoded RGB, multiplying ``emissive``); None without one.
    emissive_texture: TextureInfo | None = None


class Textures:
    """Decodes each image once (Pillow), shared by every primitive whose material uses it.

    With ``decode=False`` each image is only opened (its bytes fetched, its header read and
    checked as for decoding: format, size, the pixel limits) and stands in as a read-only
    all-zero (H, W, 4) view without memory behind it: ``player info`` reports structure, and
    decoding a large texture took seconds and gigabytes.
    """

    def __init__(self, document: GltfDocument, decode: bool = True) -> None:
        self.document = document
        self.decode = decode
        self.decoded: dict[int, np.ndarray] = {}

    def image(self, index: int) -> np.ndarray:
        """Image ``index`` as (H, W, 4) uint8 RGBA (all zeros, read-only, when not decoding)."""
        if index not in self.decoded:
            if self.decode:
                self.decoded[index] = decode_image(self.document, index)
            else:
                height, width = open_image(self.document, index, lambda picture: picture.size[::-1])
                self.decoded[index] = np.broadcast_to(np.zeros(4, dtype=np.uint8), (height, width, 4))
        return self.decoded[index]


def material(document: GltfDocument, primitive: JsonObject, textures: Textures) -> Material:
    """The primitive's material (glTF defaults when it has none)."""
    index = primitive.reference("material", "materials", None)
    if index is None:
        return Material()
    item = document.item("materials", index)
    alpha_mode = item.string("alphaMode", "OPAQUE")
    if alpha_mode not in ALPHA_MODES:
        raise document.error(
            item.at("alphaMode"), f"unknown alpha mode {alpha_mode!r} ({', '.join(ALPHA_MODES)})"
        )
    alpha_cutoff = cutoff(item)
    double_sided = item.boolean("doubleSided", False)
    pbr = item.object("pbrMetallicRoughness", None)
    factor = (1.0, 1.0, 1.0, 1.0) if pbr is None else pbr.numbers("baseColorFactor", 4, (1.0, 1.0, 1.0, 1.0))
    reference = None if pbr is None else pbr.object("baseColorTexture", None)
    emissive_reference = item.object("emissiveTexture", None)
    common = dict(
        base_color=factor,
        alpha_mode=alpha_mode,
        alpha_cutoff=alpha_cutoff,
        double_sided=double_sided,
        emissive=emission(item),
        emissive_texture=None if emissive_reference is None else texture_info(emissive_reference, textures),
    )
    if reference is None:
        return Material(**common)
    base = texture_info(reference, textures)
    return Material(
        **common,
        texture=base.image,
        uv_set=base.uv_set,
        texture_wrap=base.wrap,
        texture_filter=base.filter,
        uv_transform=base.uv_transform,
        uv_transform_at=base.uv_transform_at,
    )


def texture_info(reference: JsonObject, textures: Textures) -> TextureInfo:
    """A material's textureInfo (``baseColorTexture``, ``emissiveTexture``): its texture's image
    and sampler, the ``texCoord`` set it reads (KHR_texture_transform's when that names one) and
    the transform; a bad index, set or sampler raises, naming the field."""
    document = reference.document
    uv_set = reference.integer("texCoord", 0)
    texture = document.item("textures", reference.reference("index", "textures"))
    source = texture.reference("source", "images", None)
    wrap, filters = sampler(document, texture.reference("sampler", "samplers", None))
    transform, transform_set, where = texture_transform(reference)
    return TextureInfo(
        image=None if source is None else textures.image(source),
        uv_set=uv_set if transform_set is None else transform_set,
        wrap=wrap,
        filter=filters,
        uv_transform=transform,
        uv_transform_at=where,
        location=reference.location,
    )


def emission(item: JsonObject) -> tuple[float, float, float]:
    """A material's emitted light, linear RGB: ``emissiveFactor`` (3 numbers in [0, 1], black
    when absent) times KHR_materials_emissive_strength's ``emissiveStrength`` (a finite number
    >= 0 that float32 holds, 1 when absent)."""
    factor = item.numbers("emissiveFactor", 3, (0.0, 0.0, 0.0))
    for channel, value in enumerate(factor):
        if not 0.0 <= value <= 1.0:
            raise item.document.error(
                f"{item.at('emissiveFactor')}[{channel}]", f"must be between 0 and 1, got {value!r}"
            )
    extensions = item.object("extensions", None)
    strength = 1.0
    if extensions is not None and extensions.has(EMISSIVE_STRENGTH):
        extension = extensions.object(EMISSIVE_STRENGTH)
        strength = finite_number(extension, "emissiveStrength", 1.0)
        if not 0.0 <= strength <= FLOAT32_MAX:
            raise item.document.error(
                extension.at("emissiveStrength"),
                f"must be a number >= 0 that float32 holds (up to 3.4e38), got {strength!r}",
            )
    return (factor[0] * strength, factor[1] * strength, factor[2] * strength)


def texture_transform(reference: JsonObject) -> tuple[np.ndarray | None, int | None, str]:
    """A textureInfo's ``KHR_texture_transform``: the 2 × 3 affine map of the UVs it stands for
    (None when absent or the identity), the ``texCoord`` set it names instead (or None), and its
    location. The map is the extension's ``translation · rotation · scale``: scale first, then
    a rotation of the UVs by ``rotation`` radians counter-clockwise (which turns the image
    clockwise), then the offset."""
    extensions = reference.object("extensions", None)
    if extensions is None or not extensions.has("KHR_texture_transform"):
        return None, None, ""
    item = extensions.object("KHR_texture_transform")
    offset_u, offset_v = item.numbers("offset", 2, (0.0, 0.0))
    scale_u, scale_v = item.numbers("scale", 2, (1.0, 1.0))
    rotation = finite_number(item, "rotation", 0.0)
    uv_set = item.integer("texCoord", None)
    cos, sin = math.cos(rotation), math.sin(rotation)
    matrix = np.array([[cos * scale_u, sin * scale_v, offset_u], [-sin * scale_u, cos * scale_v, offset_v]])
    identity = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    return (None if np.array_equal(matrix, identity) else matrix), uv_set, item.location


def transformed_uvs(document: GltfDocument, look: Material | TextureInfo, uvs: np.ndarray) -> np.ndarray:
    """``uvs`` (V, 2) as ``look``'s texture (a material's base colour one, or a ``TextureInfo``)
    reads them: through its ``uv_transform`` when it has one; UVs the transform takes beyond
    float32 raise, naming the extension."""
    if look.uv_transform is None:
        return uvs
    with np.errstate(over="ignore", invalid="ignore"):
        moved = np.asarray(uvs, dtype=np.float64) @ look.uv_transform[:, :2].T + look.uv_transform[:, 2]
    if not (np.isfinite(moved).all() and np.abs(moved).max(initial=0.0) <= FLOAT32_MAX):
        raise document.error(look.uv_transform_at, "takes the texture coordinates beyond float32 (±3.4e38)")
    return moved


def finite_number(item: JsonObject, key: str, default: float) -> float:
    """A number field that must be finite (``default`` when absent)."""
    value = item.data.get(key, default)
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise item.document.error(item.at(key), f"expected a finite number, got {describe(value)}")
    return float(value)


def cutoff(item: JsonObject) -> float:
    """A material's ``alphaCutoff``: a finite number >= 0 (0.5 when absent)."""
    value = item.data.get("alphaCutoff", 0.5)
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise item.document.error(item.at("alphaCutoff"), f"expected a number, got {describe(value)}")
    if not math.isfinite(value) or value < 0:
        raise item.document.error(item.at("alphaCutoff"), f"must be a finite number >= 0, got {value!r}")
    return float(value)


def sampler(
    document: GltfDocument, index: int | None
) -> tuple[tuple[int, int], tuple[int | None, int | None]]:
    """Sampler ``index``'s (wrapS, wrapT) and (magFilter, minFilter), each enum checked."""
    if index is None:
        return (REPEAT, REPEAT), (None, None)
    item = document.item("samplers", index)
    wrap_s = enum(item, "wrapS", WRAP_MODES, REPEAT)
    wrap_t = enum(item, "wrapT", WRAP_MODES, REPEAT)
    return (wrap_s, wrap_t), (
        enum(item, "magFilter", MAG_FILTERS, None),
        enum(item, "minFilter", MIN_FILTERS, None),
    )


def enum(item: JsonObject, key: str, names: dict[int, str], default: int | None) -> int | None:
    """An integer field that must be one of ``names`` (GL enum values), ``default`` when absent."""
    value = item.integer(key, default, minimum=None)
    if value is not None and value not in names:
        valid = ", ".join(f"{code} {name}" for code, name in names.items())
        raise item.document.error(item.at(key), f"unknown value {value} ({valid})")
    return value


def image_bytes(document: GltfDocument, index: int) -> bytes:
    """The encoded bytes of image ``index``: from its bufferView or its (data or file) URI."""
    image = document.item("images", index)
    uri = image.string("uri", None)
    view = image.reference("bufferView", "bufferViews", None)
    if (uri is None) == (view is None):
        raise document.error(image.location, "an image needs exactly one of uri and bufferView")
    if view is not None:
        image.string("mimeType")
        data, offset, length, _ = buffer_view_range(document, view, image.at("bufferView"))
        if length > MAX_IMAGE_BYTES:
            raise document.error(
                image.at("bufferView"),
                f"image of {length} bytes, more than the {MAX_IMAGE_BYTES}-byte limit",
            )
        return data[offset : offset + length]
    if uri.startswith("data:"):
        return decode_data_uri(document, uri, image.at("uri"), None, None, MAX_IMAGE_BYTES)
    return document.read_external(uri, image.at("uri"), limit=MAX_IMAGE_BYTES)


def decode_image(document: GltfDocument, index: int) -> np.ndarray:
    """Image ``index`` decoded with Pillow to (H, W, 4) uint8 RGBA; undecodable data raises."""
    return open_image(document, index, lambda picture: np.array(rgba_pixels(picture)))


def open_image(document: GltfDocument, index: int, use: Callable[[Any], T]) -> T:
    """``use`` applied to image ``index`` opened with Pillow (lazily: only its header is read
    until ``use`` asks for pixels), after the checks every image gets (bytes, format, size,
    the file's pixel budget); what Pillow cannot read, in the header or in ``use``, raises a
    ``GltfFormatError`` naming the file and image once."""
    where = f"images[{index}]"
    data = image_bytes(document, index)
    try:
        from PIL import Image
    except ModuleNotFoundError:
        raise document.error(where, "decoding textures needs Pillow (pip install pillow)") from None
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error", Image.DecompressionBombWarning)
            with Image.open(io.BytesIO(data), formats=IMAGE_FORMATS) as picture:
                document.spend(  # before decoding
                    "image pixels",
                    picture.width * picture.height,
                    MAX_IMAGE_PIXELS,
                    where,
                    f"the file's images add up to more than {MAX_IMAGE_PIXELS} pixels",
                )
                return use(picture)
    except GltfFormatError:  # the pixel budget's, naming the file and image already: not twice
        raise
    except Image.UnidentifiedImageError:  # its message names the in-memory copy, not the image
        formats = f"{', '.join(IMAGE_FORMATS[:-1])} or {IMAGE_FORMATS[-1]}"
        raise document.error(where, f"cannot decode the image: not recognised as {formats}") from None
    except (
        OSError,
        ValueError,
        SyntaxError,
        Image.DecompressionBombError,
        Image.DecompressionBombWarning,
    ) as failure:
        raise document.error(where, f"cannot decode the image: {failure}") from None
