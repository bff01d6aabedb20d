"""The compiled hierarchy kernel gives what the numpy reference (compose, then chain) gives."""

from __future__ import annotations

import numpy as np
import pytest

from player import Channel, Clip, InvalidArgumentError, RotationChannel, Sampler, Track
from player.animation import world_kernel
from player.animation.binding import PoseBinding
from player.animation.skeleton import Skeleton, compose_matrices
from player.maths import quaternion as quat
from player.maths.transforms import decompose


def random_tree(rng: np.random.Generator, count: int, fixed: int = 0) -> Skeleton:
    """A random tree of ``count`` nodes (parents listed in a shuffled order), some fixed-matrix nodes."""
    parents = np.array([-1] + [int(rng.integers(0, i)) for i in range(1, count)])
    shuffle = rng.permutation(count)  # nodes need not be stored parents first
    inverse = np.argsort(shuffle)
    stored = np.where(parents[shuffle] < 0, -1, inverse[np.maximum(parents[shuffle], 0)])
    matrices = {}
    for node in rng.choice(count, fixed, replace=False):
        m = np.eye(4)
        m[:3, :3] = quat.to_matrix3(quat.normalize(rng.normal(size=4))) * rng.uniform(0.5, 2.0)
        m[:3, 3] = rng.normal(size=3)
        matrices[int(node)] = m
    return Skeleton(
        [f"n{i}" for i in range(count)],
        stored,
        translation=rng.normal(size=(count, 3)),
        rotation=rng.normal(size=(count, 4)),
        scale=rng.uniform(0.5, 2.0, (count, 3)),
        matrices=matrices,
    )


@pytest.mark.parametrize("instances", [1, 7, world_kernel.PARALLEL_FROM + 3])
def test_kernel_matches_compose_then_chain(instances: int) -> None:
    rng = np.random.default_rng(instances)
    skeleton = random_tree(rng, 17, fixed=3)
    translation = rng.normal(size=(instances, 17, 3))
    rotation = rng.normal(size=(instances, 17, 4))  # not unit: scaled out as to_matrix3 does
    scale = rng.uniform(-2.0, 2.0, (instances, 17, 3))  # mirrored and non-uniform too
    expected = skeleton.world_matrices(skeleton.local_matrices(translation, rotation, scale))
    got = skeleton.world_from_trs(translation, rotation, scale)
    np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-12)


def test_kernel_broadcasts_leading_axes_and_rest_values() -> None:
    rng = np.random.default_rng(3)
    skeleton = random_tree(rng, 6)
    rotation = quat.normalize(rng.normal(size=(2, 3, 6, 4)))
    got = skeleton.world_from_trs(skeleton.translation, rotation, skeleton.scale)
    assert got.shape == (2, 3, 6, 4, 4)
    expected = skeleton.world_matrices(
        skeleton.local_matrices(skeleton.translation, rotation, skeleton.scale)
    )
    np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-12)
    rest = skeleton.world_from_trs(skeleton.translation, skeleton.rotation, skeleton.scale)
    np.testing.assert_allclose(rest, skeleton.rest_world(), rtol=1e-12, atol=1e-12)


def test_deep_chain_and_empty_skeleton() -> None:
    count = 300
    chain = Skeleton(
        [f"j{i}" for i in range(count)],
        np.arange(count) - 1,
        translation=np.tile([0.0, 1.0, 0.0], (count, 1)),
    )
    world = chain.world_from_trs(chain.translation, chain.rotation, chain.scale)
    np.testing.assert_allclose(world[-1, :3, 3], [0.0, count, 0.0])
    empty = Skeleton([], [])
    assert empty.world_from_trs(np.zeros((4, 0, 3)), np.zeros((4, 0, 4)), np.ones((4, 0, 3))).shape == (
        4,
        0,
        4,
        4,
    )


def test_kernel_rejects_transforms_for_the_wrong_node_count() -> None:
    skeleton = random_tree(np.random.default_rng(1), 5)
    with pytest.raises(InvalidArgumentError, match="5 nodes"):
        skeleton.world_from_trs(np.zeros((2, 4, 3)), np.zeros((2, 4, 4)), np.ones((2, 4, 3)))


@pytest.mark.parametrize("instances", [3, world_kernel.PARALLEL_FROM + 1])
def test_base_matrices_out_arrays_and_float32_gl_rows(instances: int) -> None:
    rng = np.random.default_rng(9)
    skeleton = random_tree(rng, 9, fixed=2)
    translation = rng.normal(size=(instances, 9, 3))
    rotation = quat.normalize(rng.normal(size=(instances, 9, 4)))
    base = np.tile(np.eye(4), (instances, 1, 1))
    base[:, :3, :3] *= rng.uniform(0.5, 2.0, (instances, 1, 1))
    base[:, :3, 3] = rng.normal(size=(instances, 3))
    expected = base[:, None] @ skeleton.world_matrices(
        skeleton.local_matrices(translation, rotation, skeleton.scale)
    )
    out = np.empty((instances, 9, 4, 4))
    got = skeleton.world_from_trs(translation, rotation, skeleton.scale, base=base, out=out)
    assert got is out
    np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-12)
    gl = skeleton.gl_world_from_trs(translation, rotation, skeleton.scale, base=base)
    assert gl.dtype == np.float32
    np.testing.assert_array_equal(gl, got[..., :3, :].astype(np.float32))  # one chain, rounded once
    with pytest.raises(InvalidArgumentError, match="out must be"):
        skeleton.world_from_trs(
            translation, rotation, skeleton.scale, out=np.empty((instances, 9, 4, 4), np.float32)
        )


def test_binding_gl_rows_equal_the_world_matrices_converted() -> None:
    rng = np.random.default_rng(4)
    skeleton = random_tree(rng, 6)
    clip = Clip(
        "spin",
        [
            Track(name, "rotation", RotationChannel([0.0, 1.0], quat.normalize(rng.normal(size=(2, 4)))))
            for name in skeleton.names[:4]
        ],
    )
    sampler = Sampler(clip, 5)
    binding = PoseBinding(skeleton, sampler.compiled)
    pose = sampler.sample(rng.uniform(0.0, 1.0, 5))
    expected = binding.world_matrices(pose)[..., :3, :].astype(np.float32)  # the top rows
    np.testing.assert_array_equal(binding.gl_matrices(pose), expected)
    projective = np.eye(4)
    projective[3, 2] = 0.5
    with pytest.raises(InvalidArgumentError, match="affine"):
        binding.gl_matrices(pose, base=projective)  # instance rows hold affine matrices only


@pytest.mark.parametrize("projective", ["base", "fixed"])
def test_matrices_with_a_projective_last_row_are_chained_in_full(projective: str) -> None:
    # Affine inputs chain three rows only; a base or fixed matrix with another last row must
    # switch the kernel to full 4x4 products, or the last rows come out as 0 0 0 1.
    rng = np.random.default_rng(12)
    skeleton = random_tree(rng, 7, fixed=2)
    if projective == "fixed":
        node = int(np.flatnonzero(skeleton.matrix_nodes)[0])
        matrices = {int(n): skeleton.local_rest[n] for n in np.flatnonzero(skeleton.matrix_nodes)}
        matrices[node] = matrices[node].copy()
        matrices[node][3] = [0.1, -0.2, 0.3, 0.9]
        skeleton = Skeleton(
            list(skeleton.names),
            skeleton.parents,
            translation=skeleton.translation,
            rotation=skeleton.rotation,
            scale=skeleton.scale,
            matrices=matrices,
        )
    base = np.tile(np.eye(4), (5, 1, 1))
    if projective == "base":
        base[:, 3, :3] = rng.normal(size=(5, 3))
    translation = rng.normal(size=(5, 7, 3))
    rotation = quat.normalize(rng.normal(size=(5, 7, 4)))
    expected = base[:, None] @ skeleton.world_matrices(
        skeleton.local_matrices(translation, rotation, skeleton.scale)
    )
    got = skeleton.world_from_trs(translation, rotation, skeleton.scale, base=base)
    assert not np.allclose(expected[..., 3, :], [0.0, 0.0, 0.0, 1.0])
    np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-12)


def test_serial_and_parallel_kernels_are_cached_apart() -> None:
    # numba's on-disk cache keys a function by its qualified name and argument types, not by
    # its options: compiled from one function, whichever of serial and parallel was cached
    # first would serve both (a large crowd then ran on one core).
    names = {
        kernel.py_func.__qualname__ for kernel in (world_kernel._world_serial, world_kernel._world_parallel)
    }
    assert len(names) == 2
    assert world_kernel._world_parallel.targetoptions.get("parallel")
    assert not world_kernel._world_serial.targetoptions.get("parallel")


@pytest.mark.parametrize("count", [1, 3000])  # the serial and the parallel kernel
def test_bad_local_transforms_raise_the_same_error_at_any_crowd_size(count: int) -> None:
    """A zero quaternion gave a bare ZeroDivisionError from inside numba for one instance and a
    silently NaN matrix for 3000; NaN in a float array passed through."""
    skeleton = Skeleton(["a", "b"], [-1, 0])
    translation, scale = np.zeros((count, 2, 3)), np.ones((count, 2, 3))
    rotation = np.tile([0.0, 0.0, 0.0, 1.0], (count, 2, 1))
    rotation[count - 1, 1] = 0.0
    with pytest.raises(InvalidArgumentError, match=f"instance {count - 1}: a rotation quaternion has zero"):
        skeleton.world_from_trs(translation, rotation, scale)
    rotation[count - 1, 1] = [0.0, 0.0, 0.0, 1.0]
    translation[count // 2, 0, 2] = np.nan
    with pytest.raises(InvalidArgumentError, match=f"instance {count // 2}: translation must be finite"):
        skeleton.gl_world_from_trs(translation, rotation, scale)
    translation[count // 2, 0, 2] = 1e308  # large but finite values are no error
    assert skeleton.world_from_trs(translation, rotation, scale)[count // 2, 1, 2, 3] == 1e308


def test_world_from_trs_refuses_mismatched_and_bad_inputs_by_field() -> None:
    skeleton = Skeleton(["a", "b"], [-1, 0])
    unit = np.tile([0.0, 0.0, 0.0, 1.0], (2, 2, 1))
    with pytest.raises(InvalidArgumentError, match="same leading shape") as caught:
        skeleton.world_from_trs(
            np.zeros((2, 2, 3)), np.tile([0.0, 0.0, 0.0, 1.0], (3, 2, 1)), np.ones((2, 2, 3))
        )
    assert caught.value.field == "translation"
    for base, reason in ((np.full((2, 4, 4), np.nan), "finite"), ("abc", "not text")):
        with pytest.raises(InvalidArgumentError, match=f"base must be .*{reason}"):
            skeleton.world_from_trs(np.zeros((2, 2, 3)), unit, np.ones((2, 2, 3)), base=base)
    empty = skeleton.gl_world_from_trs(np.zeros((0, 2, 3)), np.zeros((0, 2, 4)), np.zeros((0, 2, 3)))
    assert empty.shape == (0, 2, 3, 4)


def test_unbound_tracks_after_the_bound_ones_are_ignored() -> None:
    """strict=False with an unbound target listed last: the pose's rows were passed through as
    if in node order and the shapes did not match."""
    skeleton = Skeleton(["a", "b"], [-1, 0])
    tracks = [
        Track(name, "translation", Channel([0.0, 1.0], [[0.0, 0.0, 0.0], [1.0, 2.0, 3.0]]))
        for name in ("a", "b", "zzz")
    ]
    clip = Clip("c", tracks)
    binding = PoseBinding(skeleton, clip.compile(), strict=False)
    assert binding.unbound == ["zzz.translation"]
    world = binding.world_matrices(Sampler(clip, 2).sample(np.array([0.0, 1.0])))
    np.testing.assert_allclose(world[1, 1, :3, 3], [2.0, 4.0, 6.0])


@pytest.mark.parametrize("bad", [[np.inf, 0.0, 0.0, 1.0], [1e200, 0.0, 0.0, 1.0]])
def test_infinite_or_overflowing_quaternions_are_refused_and_huge_translations_are_not(bad: list) -> None:
    """[inf, 0, 0, 1] and [1e200, 0, 0, 1] gave silently NaN matrices (the squared length
    overflowed, so the scale was 0); a root at 1e308 was refused as a zero quaternion (the
    finiteness sum overflowed)."""
    skeleton = Skeleton(["a", "b"], [-1, 0])
    translation, scale = np.zeros((1, 2, 3)), np.ones((1, 2, 3))
    rotation = np.tile([0.0, 0.0, 0.0, 1.0], (1, 2, 1))
    rotation[0, 1] = bad
    with pytest.raises(
        InvalidArgumentError, match=r"instance 0: (rotation must be finite|a rotation quaternion)"
    ):
        skeleton.world_from_trs(translation, rotation, scale)
    rotation[0, 1] = [0.0, 0.0, 0.0, 1.0]
    translation[0, 0] = [1e308, 1e308, 0.0]
    np.testing.assert_array_equal(
        skeleton.world_from_trs(translation, rotation, scale)[0, 0, :3, 3], [1e308, 1e308, 0.0]
    )


@pytest.mark.parametrize(
    ("field", "row", "bad"),
    [
        ("translation", 0, [np.nan, 0.0, 0.0]),
        ("rotation", 1, [np.inf, 0.0, 0.0, 1.0]),
        ("rotation", 1, [0.0, 0.0, 0.0, 0.0]),
        ("rotation", 1, [1e200, 0.0, 0.0, 1.0]),
        ("rotation", 1, [1e-200, 0.0, 0.0, 0.0]),
        ("scale", 2, [1.0, np.nan, 1.0]),
    ],
)
def test_local_matrices_refuse_what_world_from_trs_refuses_by_field(field: str, row: int, bad: list) -> None:
    """world_from_trs is documented as base @ world_matrices(local_matrices(...)), but
    local_matrices returned NaN matrices for NaN or inf TRS and for a 1e200 quaternion, and
    refused a zero one with no field; a fixed-matrix node's TRS is not used by either."""
    skeleton = Skeleton(["a", "b", "c"], [-1, 0, 0], matrices={2: 2.0 * np.eye(4)})
    trs = [np.zeros((1, 3, 3)), np.tile([0.0, 0.0, 0.0, 1.0], (1, 3, 1)), np.ones((1, 3, 3))]
    index = ("translation", "rotation", "scale").index(field)
    trs[index][0, 1] = bad
    for run in (skeleton.local_matrices, skeleton.world_from_trs):
        with pytest.raises(InvalidArgumentError) as caught:
            run(*trs)
        assert caught.value.field == field
    trs[index][0, 1] = trs[index][0, 0]
    trs[index][0, 2] = bad  # node c has a fixed matrix: its TRS is ignored
    local = skeleton.local_matrices(*trs)
    np.testing.assert_array_equal(local[0, 2], 2.0 * np.eye(4))
    np.testing.assert_array_equal(skeleton.world_matrices(local), skeleton.world_from_trs(*trs))


def test_decompose_inverts_compose_and_matrix_nodes_report_their_trs() -> None:
    """``transforms.decompose`` gives back T, R, S that compose to the same matrix (negative and
    zero scales too; a sheared matrix gets the nearest rotation), and a skeleton's matrix nodes
    report that decomposition as their rest TRS, without touching the caller's arrays."""
    rng = np.random.default_rng(7)
    translation = rng.normal(size=(40, 3))
    rotation = quat.normalize(rng.normal(size=(40, 4)))
    scale = rng.uniform(0.2, 3.0, size=(40, 3))
    scale[:8, 1] *= -1.0  # mirrored
    scale[8:10] = (0.0, 1.5, 2.0)  # flattened
    matrices = compose_matrices(translation, rotation, scale)
    t, r, s = decompose(matrices)
    np.testing.assert_allclose(compose_matrices(t, r, s), matrices, atol=1e-13)
    np.testing.assert_allclose(t, translation, atol=0.0)
    plain = slice(10, None)  # positive scales: the decomposition is the one composed
    np.testing.assert_allclose(s[plain], scale[plain], rtol=1e-13)
    np.testing.assert_allclose(np.abs(np.sum(r[plain] * rotation[plain], axis=-1)), 1.0, atol=1e-13)
    sheared = np.eye(4)
    sheared[0, 1] = 0.3
    t, r, s = decompose(sheared)
    nearest = quat.to_matrix3(r)
    np.testing.assert_allclose(nearest @ nearest.T, np.eye(3), atol=1e-14)
    u, _, vt = np.linalg.svd(sheared[:3, :3])
    np.testing.assert_allclose(nearest, u @ vt, atol=1e-14)

    given = np.zeros((2, 3))
    skeleton = Skeleton(["root", "fixed"], [-1, 0], translation=given, matrices={1: matrices[3]})
    np.testing.assert_allclose(skeleton.translation[1], translation[3], atol=0.0)
    np.testing.assert_allclose(
        compose_matrices(skeleton.translation, skeleton.rotation, skeleton.scale)[1], matrices[3], atol=1e-13
    )
    assert not given.any()
    np.testing.assert_array_equal(skeleton.rest_world()[1], matrices[3])
