"""Every file of the hostile corpus (tests/hostile/make_corpus.py) fails cleanly.

Through the Python API each raises its documented error class (a ``PlayerError``; never a
KeyError, IndexError, MemoryError, RecursionError ...) with a one-line message naming the file
and the field; through the CLI each exits with status 2 and exactly one line on stderr, without a
traceback or a warning. Everything runs in subprocesses under a memory limit and a timeout, so
a file that would allocate gigabytes, recurse or hang fails its own test instead of the run.
"""

from __future__ import annotations

import base64
import json
import os
import resource
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
from hostile.make_corpus import (
    BASE_FILES,
    FORMAT_ERRORS,
    HUGE_COUNT,
    SCENE,
    Case,
    build,
    cases,
    data_uri,
    gltf_bytes,
    gltf_parts,
    tiny_png,
    with_texture,
)

from player.apps.cli import main
from player.errors import BvhFormatError, FileReadError, GltfFormatError, InvalidArgumentError, PlayerError
from player.loaders.clip_file import save_clip
from player.loaders.files import load_clips, load_model
from player.loaders.gltf import container, load_gltf, materials
from player.loaders.hierarchy import MAX_DEPTH, hierarchy_problem
from player.loaders.scene_file import MAX_SCENE_BYTES, load_scene

REPO = Path(__file__).resolve().parents[1]
RUNNER = REPO / "tests" / "hostile" / "run_cases.py"
#: Address-space limit of every subprocess (numpy, numba and the interpreter fit well inside).
MEMORY_LIMIT = 1536 << 20
#: Wall-clock limit of one subprocess.
TIMEOUT = 60.0
CASES = cases()
_, BASE_BINARY = gltf_parts()
CLI_CASES = [case for case in CASES if case.cli]


def limited() -> None:
    """preexec_fn of the subprocesses: cap the address space (and core dumps)."""
    resource.setrlimit(resource.RLIMIT_AS, (MEMORY_LIMIT, MEMORY_LIMIT))
    resource.setrlimit(resource.RLIMIT_CORE, (0, 0))


def environment() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(REPO), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    env["PYTHONWARNINGS"] = "default"
    return env


def run_batch(folder: Path, names: list[str]) -> dict[str, dict[str, Any]]:
    """Results of ``run_cases.py`` for ``names``; a file that kills or hangs the process gets a
    ``crash`` entry and the rest run in a fresh process."""
    results: dict[str, dict[str, Any]] = {}
    pending = list(names)
    while pending:
        started = time.monotonic()
        try:
            done = subprocess.run(
                [sys.executable, str(RUNNER), str(folder), *pending],
                capture_output=True,
                text=True,
                timeout=TIMEOUT,
                preexec_fn=limited,
                env=environment(),
                check=False,
            )
            stdout, stderr, why = done.stdout, done.stderr, f"exit status {done.returncode}"
        except subprocess.TimeoutExpired as expired:
            stdout = expired.stdout.decode() if isinstance(expired.stdout, bytes) else expired.stdout or ""
            stderr = expired.stderr.decode() if isinstance(expired.stderr, bytes) else expired.stderr or ""
            why = f"timed out after {time.monotonic() - started:.0f} s"
        running = None
        for line in stdout.splitlines():
            record = json.loads(line)
            if "start" in record:
                running = record["start"]
            else:
                results[record["name"]] = record
                running = None
        if running is None:
            missing = [name for name in pending if name not in results]
            for name in missing:
                results[name] = {"crash": f"never ran ({why}): {stderr[-2000:]}"}
            break
        results[running] = {"crash": f"{why} while loading it: {stderr[-2000:]}"}
        pending = pending[pending.index(running) + 1 :]
    return results


@pytest.fixture(scope="module")
def corpus(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("corpus")
    build(folder)
    return folder


@pytest.fixture(scope="module")
def results(corpus: Path) -> dict[str, dict[str, Any]]:
    """Every case through the API and the CLI's main, in one limited subprocess per format."""
    collected: dict[str, dict[str, Any]] = {}
    for fmt in sorted({case.format for case in CASES}):
        collected.update(run_batch(corpus, [case.name for case in CASES if case.format == fmt]))
    return collected


def test_the_corpus_is_large_and_well_formed() -> None:
    per_format = {fmt: sum(case.format == fmt for case in CASES) for fmt in FORMAT_ERRORS}
    assert all(count >= 15 for count in per_format.values()), per_format
    for case in CASES:
        assert issubclass(case.error, PlayerError)
        assert case.fragment
    assert cases() == CASES  # deterministic


def test_the_base_files_load(corpus: Path) -> None:
    for name, fmt in BASE_FILES.items():
        if fmt == "scene":
            assert load_scene(corpus / name).characters[0].count == 4
        elif fmt == "clip":
            assert load_clips(corpus / name)[1]["wave"].duration == 1.0
        else:
            model = load_model(corpus / name)
            assert model.skeleton.count >= 3 and model.clips


def check_message(case: Case, message: str) -> None:
    assert Path(case.name).name in message, message
    assert case.fragment in message, f"{case.fragment!r} not in {message!r}"
    assert "\n" not in message, message


@pytest.mark.parametrize("case", CASES, ids=[case.name for case in CASES])
def test_api_raises_the_documented_error(case: Case, results: dict[str, dict[str, Any]]) -> None:
    result = results[case.name]
    assert "crash" not in result, result["crash"]
    api = result["api"]
    assert api["type"] is not None, "loaded without an error"
    assert api["player_error"], api.get("traceback", api)
    assert case.error.__name__ in api["classes"], f"{api['type']} is not a {case.error.__name__}: {api}"
    check_message(case, api["message"])
    assert not result["warnings"], result["warnings"]


@pytest.mark.parametrize("case", CASES, ids=[case.name for case in CASES])
def test_cli_exits_2_with_one_line(case: Case, results: dict[str, dict[str, Any]]) -> None:
    result = results[case.name]
    assert "crash" not in result, result["crash"]
    cli = result["cli"]
    assert "exception" not in cli, cli["exception"].get("traceback", cli)
    assert cli["status"] == 2, cli
    lines = cli["stderr"].splitlines()
    assert len(lines) == 1 and lines[0].startswith("player: error: "), cli["stderr"]
    check_message(case, lines[0])


@pytest.fixture(scope="module")
def real_cli(corpus: Path) -> dict[str, subprocess.CompletedProcess[str] | str]:
    """``python -m player`` on the ``cli`` cases, a few processes at a time, each limited."""
    outcome: dict[str, subprocess.CompletedProcess[str] | str] = {}
    running: list[tuple[Case, list[str], subprocess.Popen[str], float]] = []

    def finish(entry: tuple[Case, list[str], subprocess.Popen[str], float]) -> None:
        case, command, process, started = entry
        try:
            stdout, stderr = process.communicate(timeout=max(1.0, TIMEOUT - (time.monotonic() - started)))
        except subprocess.TimeoutExpired:
            process.kill()
            process.communicate()
            outcome[case.name] = f"timed out after {TIMEOUT:.0f} s"
            return
        outcome[case.name] = subprocess.CompletedProcess(command, process.returncode, stdout, stderr)

    for case in CLI_CASES:
        path = corpus / case.name
        if case.format == "scene":
            command = ["render", str(path), "--out", str(corpus / "render.png"), "--quiet"]
        else:
            command = ["info", str(path)]
        command = [sys.executable, "-m", "player", *command]
        process = subprocess.Popen(
            command,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            preexec_fn=limited,
            env=environment(),
            cwd=corpus,
        )
        running.append((case, command, process, time.monotonic()))
        if len(running) >= 4:
            finish(running.pop(0))
    for entry in running:
        finish(entry)
    return outcome


@pytest.mark.parametrize("case", CLI_CASES, ids=[case.name for case in CLI_CASES])
def test_real_cli_process(case: Case, real_cli: dict[str, subprocess.CompletedProcess[str] | str]) -> None:
    done = real_cli[case.name]
    assert not isinstance(done, str), done
    assert "Traceback" not in done.stderr, done.stderr
    assert done.returncode == 2, (done.returncode, done.stderr)
    lines = done.stderr.splitlines()
    assert len(lines) == 1, done.stderr
    check_message(case, lines[0])


# -- limits and confinement, in process (small files) ---------------------------------------------
def write_gltf(folder: Path, change: Callable[[dict[str, Any]], Any], name: str = "model.gltf") -> Path:
    document, binary = gltf_parts()
    change(document)
    path = folder / name
    path.write_bytes(gltf_bytes(document, binary))
    return path


def textured(uri: str | None = None, view: bool = False) -> Callable[[dict[str, Any]], None]:
    """The base model with a texture from ``uri``, or (``view``) from a new bufferView of the PNG."""

    def change(document: dict[str, Any]) -> None:
        with_texture(uri)(document)
        if view:
            png = tiny_png()
            document["buffers"] = [
                {"byteLength": len(BASE_BINARY), "uri": data_uri(BASE_BINARY)},
                {"byteLength": len(png), "uri": data_uri(png)},
            ]
            document["bufferViews"].append({"buffer": 1, "byteLength": len(png)})
            document["images"] = [{"bufferView": len(document["bufferViews"]) - 1, "mimeType": "image/png"}]

    return change


def test_images_are_size_checked_before_decoding(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    (tmp_path / "tex.png").write_bytes(tiny_png())
    sources = {
        "file": textured("tex.png"),
        "data": textured(data_uri(tiny_png(), "image/png")),
        "view": textured(view=True),
    }
    for name, change in sources.items():
        model = load_gltf(write_gltf(tmp_path, change, f"{name}.gltf"))
        assert model.meshes[0].texture is not None and model.meshes[0].texture.shape == (1, 1, 4)
    decoded: list[int] = []
    real_decode = base64.b64decode
    monkeypatch.setattr(materials, "MAX_IMAGE_BYTES", 16)
    monkeypatch.setattr(
        container.base64, "b64decode", lambda data, **kw: decoded.append(1) or real_decode(data, **kw)
    )
    for name, error, fragment in (
        ("file", FileReadError, "larger than the 16-byte limit"),
        ("data", GltfFormatError, "more than the 16-byte limit"),
        ("view", GltfFormatError, "more than the 16-byte limit"),
    ):
        decoded.clear()
        with pytest.raises(error, match=fragment) as caught:
            load_gltf(tmp_path / f"{name}.gltf")
        assert f"{name}.gltf" in str(caught.value) and "images[0]" in str(caught.value)
        if name == "data":
            assert len(decoded) == 1  # the buffer's URI only: the image's was refused undecoded


def test_buffer_data_uri_is_refused_before_decoding(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    def fail(*_: object, **__: object) -> bytes:
        raise AssertionError("decoded although the size is wrong")

    monkeypatch.setattr(container.base64, "b64decode", fail)
    for length in (HUGE_COUNT, 8):
        path = write_gltf(
            tmp_path, lambda d, n=length: d.update(buffers=[{"byteLength": n, "uri": data_uri(BASE_BINARY)}])
        )
        with pytest.raises(GltfFormatError, match=r"buffers\[0\]\.uri: base64 data holds about"):
            load_gltf(path)


def test_symlinks_inside_the_folder_load(tmp_path: Path) -> None:
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "tex.png").write_bytes(tiny_png())
    (tmp_path / "link.png").symlink_to(tmp_path / "sub" / "tex.png")
    (tmp_path / "folder_link").symlink_to(tmp_path / "sub")
    for uri in ("link.png", "folder_link/tex.png", "sub/../link.png"):
        assert load_gltf(write_gltf(tmp_path, textured(uri))).meshes[0].texture is not None


def chain_gltf(folder: Path, depth: int) -> Path:
    def change(document: dict[str, Any]) -> None:
        document.clear()
        nodes: list[dict[str, Any]] = [{"children": [i + 1]} for i in range(depth - 1)]
        document.update(asset={"version": "2.0"}, nodes=[*nodes, {}])

    return write_gltf(folder, change, f"chain{depth}.gltf")


def nested_bvh(folder: Path, depth: int) -> Path:
    lines = ["HIERARCHY", "ROOT j0", "{", "OFFSET 0 0 0", "CHANNELS 1 Xrotation"]
    for index in range(1, depth):
        lines += [f"JOINT j{index}", "{", "OFFSET 0 1 0", "CHANNELS 0"]
    lines += ["}"] * depth + ["MOTION", "Frames: 1", "Frame Time: 0.1", "5", ""]
    path = folder / f"nested{depth}.bvh"
    path.write_text("\n".join(lines))
    return path


def test_the_deepest_allowed_hierarchy_loads_and_one_more_level_fails(tmp_path: Path) -> None:
    assert load_model(chain_gltf(tmp_path, MAX_DEPTH)).skeleton.count == MAX_DEPTH
    with pytest.raises(GltfFormatError, match=rf"nodes\[{MAX_DEPTH}\]: .*more than {MAX_DEPTH} levels deep"):
        load_model(chain_gltf(tmp_path, MAX_DEPTH + 1))
    model = load_model(nested_bvh(tmp_path, MAX_DEPTH))
    assert model.skeleton.count == MAX_DEPTH and len(model.skeleton.levels) == MAX_DEPTH
    with pytest.raises(BvhFormatError, match=rf"JOINT 'j{MAX_DEPTH}' is nested more than {MAX_DEPTH} levels"):
        load_model(nested_bvh(tmp_path, MAX_DEPTH + 1))


def test_hierarchy_problem_finds_cycles_and_depth() -> None:
    assert hierarchy_problem([-1, 0, 0, 1, 3]) is None
    assert hierarchy_problem([]) is None
    assert hierarchy_problem([-1, 2, 3, 1]) == (
        1,
        "node 1 is its own ancestor (a cycle of parents: 1 -> 2 -> 3 -> 1)",
    )
    assert "(20 nodes)" in str(hierarchy_problem([*range(1, 20), 0]))
    assert hierarchy_problem([0]) == (0, "node 0 is its own ancestor (a cycle of parents: 0 -> 0)")
    deep = [-1, *range(MAX_DEPTH)]
    assert hierarchy_problem(deep) == (
        MAX_DEPTH,
        f"node {MAX_DEPTH} is {MAX_DEPTH + 1} levels deep: "
        f"the hierarchy is more than {MAX_DEPTH} levels deep",
    )


def test_special_and_oversized_files_are_refused_unread(tmp_path: Path) -> None:
    big = tmp_path / "big.scene.toml"
    with big.open("wb") as stream:
        stream.truncate(MAX_SCENE_BYTES + 1)  # sparse: nothing is written
    with pytest.raises(FileReadError, match="larger than the"):
        load_scene(big)
    pipe = tmp_path / "pipe.clip.json"
    os.mkfifo(pipe)
    os.mkfifo(tmp_path / "pipe.scene.toml")
    os.mkfifo(tmp_path / "pipe.bvh")
    for loader, name in (
        (load_clips, "pipe.clip.json"),
        (load_scene, "pipe.scene.toml"),
        (load_model, "pipe.bvh"),
    ):
        with pytest.raises(FileReadError, match="not a regular file"):
            loader(tmp_path / name)


def test_a_scene_whose_model_is_broken_fails_cleanly_in_the_cli(
    corpus: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    scene = corpus / "broken_model.scene.toml"
    scene.write_text(SCENE.replace('"valid.glb"', '"glb_truncated.glb"'))
    assert load_scene(scene).characters[0].model == str(corpus / "glb_truncated.glb")
    assert main(["render", str(scene), "--out", str(corpus / "out.png"), "--quiet"]) == 2
    lines = capsys.readouterr().err.splitlines()
    assert len(lines) == 1 and "glb_truncated.glb: header.length" in lines[0]


def test_an_unwritable_clip_output_is_a_clean_error(corpus: Path, capsys: pytest.CaptureFixture[str]) -> None:
    clip = load_clips(corpus / "valid.clip.json")[1]["wave"]
    with pytest.raises(InvalidArgumentError, match=r"cannot write .*missing_folder.*No such file"):
        save_clip(clip, corpus / "missing_folder" / "out.clip.json")
    with pytest.raises(InvalidArgumentError, match=r"cannot write .*a_folder.glb.*Is a directory"):
        save_clip(clip, corpus / "a_folder.glb")
    (corpus / "folder.clip.json").mkdir(exist_ok=True)
    for out, reason in (("folder.clip.json", "is a directory"), ("a_folder.glb", "must end in .clip.json")):
        assert main(["bake", str(corpus / "valid.bvh"), "--fps", "10", "--out", str(corpus / out)]) == 2
        lines = capsys.readouterr().err.splitlines()
        assert len(lines) == 1 and out in lines[0] and reason in lines[0]
