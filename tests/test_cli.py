"""The ``player`` command line: ``player sample`` output and one-line errors with status 2."""

from __future__ import annotations

import json
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

import player
from player.animation.fitting import raw_samples
from player.apps.cli import main


def _run(*arguments: str) -> subprocess.CompletedProcess[str]:
    """Run the real command line in a child process, as a user would."""
    return subprocess.run(
        [sys.executable, "-m", "player", *arguments], capture_output=True, text=True, timeout=60, check=False
    )


def _run_on_a_terminal(*arguments: str) -> tuple[int, str, str]:
    """``_run`` with stderr on a pseudo-terminal, as in a shell: exit status, stdout and what the
    terminal received (progress bars are drawn only there)."""
    import fcntl
    import os
    import pty
    import struct
    import termios

    master, terminal = pty.openpty()
    # 24 rows of 100 columns: a new pseudo-terminal is 0 wide, where tqdm draws an empty bar.
    fcntl.ioctl(terminal, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 100, 0, 0))
    with subprocess.Popen(
        [sys.executable, "-m", "player", *arguments], stdout=subprocess.PIPE, stderr=terminal, text=True
    ) as child:
        os.close(terminal)
        received = bytearray()
        while True:
            try:
                chunk = os.read(master, 65536)
            except OSError:  # EIO: the child closed its end
                break
            if not chunk:
                break
            received += chunk
        os.close(master)
        stdout = child.stdout.read()
        status = child.wait(timeout=60)
    return status, stdout, received.decode(errors="replace")


def _drawn(terminal: str) -> str:
    """What a command drew on its terminal, less the notice that a first run compiles its loops
    (shown there after a second: whether it shows depends on numba's cache, not on the command)."""
    return "".join(line for line in terminal.splitlines(True) if not line.startswith("player: compiling"))


def test_sample_prints_every_channel_at_every_time(wave_clip_path: Path) -> None:
    result = _run("sample", str(wave_clip_path), "--at", "0", "0.25", "1.5")
    assert result.returncode == 0, result.stderr
    document = json.loads(result.stdout)
    clip = player.load_clip(wave_clip_path)
    assert document["clip"] == "wave"
    assert document["times"] == [0.0, 0.25, 1.5]
    assert [(c["target"], c["path"]) for c in document["channels"]] == [
        (t.target, t.path) for t in clip.tracks
    ]
    for entry, track in zip(document["channels"], clip.tracks, strict=True):
        expected = track.channel.evaluate(np.array(document["times"]))
        np.testing.assert_allclose(np.array(entry["values"]), expected, rtol=0, atol=1e-12)
    blink = next(c for c in document["channels"] if c["path"] == "blink")
    assert all(isinstance(v, float) for v in blink["values"])  # scalar channel: plain numbers


def test_sequential_and_random_modes_print_the_same(
    wave_clip_path: Path, capsys: pytest.CaptureFixture
) -> None:
    times = [str(t) for t in np.linspace(-1, 5, 25)]
    outputs = []
    for mode in ("sequential", "random"):
        assert main(["sample", str(wave_clip_path), "--mode", mode, "--at", *times]) == 0
        outputs.append(capsys.readouterr().out)
    assert outputs[0] == outputs[1]


@pytest.mark.parametrize(
    ("arguments", "needle"),
    [
        (["sample", "{missing}", "--at", "0"], "no such file"),
        (["sample", "{bad}", "--at", "0"], "keys[1].time"),
        (["sample", "{wave}", "--at", "nan"], "finite"),
        (["sample", "{wave}", "--at", "x"], "invalid"),
        (["sample", "{wave}"], "--at"),
        (["dance"], "invalid choice"),
        ([], "required"),
    ],
)
def test_errors_are_one_line_on_stderr_with_status_2(
    tmp_path: Path, wave_clip_path: Path, arguments: list[str], needle: str
) -> None:
    bad = tmp_path / "bad.clip.json"
    bad.write_text(
        '{"format": "player.clip", "version": 1, "channels": [{"target": "a", "path": "x", '
        '"keys": [{"time": 1, "value": 0}, {"time": 0, "value": 1}]}]}'
    )
    paths = {"missing": str(tmp_path / "missing.json"), "bad": str(bad), "wave": str(wave_clip_path)}
    result = _run(*[a.format(**paths) for a in arguments])
    assert result.returncode == 2
    assert result.stdout == ""
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert needle in lines[0]
    assert "Traceback" not in result.stderr


SAMPLES = Path(__file__).resolve().parents[1].parent / "shared" / "samples"
FOX = SAMPLES / "gltf" / "Fox" / "glTF-Binary" / "Fox.glb"
SINUSOIDAL = SAMPLES / "bvh" / "sinusoidal.bvh"
RIGGED = SAMPLES / "gltf" / "RiggedSimple" / "glTF-Binary" / "RiggedSimple.glb"


def test_info_of_a_gltf_model_text_and_json() -> None:
    text = _run("info", str(FOX))
    assert text.returncode == 0, text.stderr
    assert "26 nodes" in text.stdout and "1 skins" in text.stdout
    assert "animation 'Walk'" in text.stdout and "LINEAR" in text.stdout
    document = json.loads(_run("info", str(FOX), "--json").stdout)
    assert [a["name"] for a in document["animations"]] == ["Survey", "Walk", "Run"]
    assert (document["nodes"], document["skins"], document["primitives"]) == (26, 1, 1)
    walk = document["animations"][1]
    assert walk["channels"] == 21 and walk["interpolations"] == ["LINEAR"]
    assert walk["duration"] == pytest.approx(0.708333, abs=1e-5)
    assert document["skipped_primitives"] == []


def test_info_lists_the_primitives_it_skips(tmp_path: Path) -> None:
    """As the README says: points and lines are skipped, and listed by player info."""
    box = json.loads((SAMPLES / "gltf" / "Box" / "glTF" / "Box.gltf").read_text())
    primitive = box["meshes"][0]["primitives"][0]
    box["meshes"][0]["primitives"] += [{**primitive, "mode": 0}, {**primitive, "mode": 1}]
    for buffer in box["buffers"]:  # the copy reads the sample's buffer where it lies
        buffer["uri"] = (
            "data:application/octet-stream;base64,"
            + __import__("base64")
            .b64encode((SAMPLES / "gltf" / "Box" / "glTF" / buffer["uri"]).read_bytes())
            .decode()
        )
    path = tmp_path / "points.gltf"
    path.write_text(json.dumps(box))
    document = json.loads(_run("info", str(path), "--json").stdout)
    assert document["skipped_primitives"] == [
        "meshes[0].primitives[1] (POINTS)",
        "meshes[0].primitives[2] (LINES)",
    ]
    text = _run("info", str(path)).stdout
    assert "skipped (not drawn): meshes[0].primitives[1] (POINTS)" in text


def test_info_of_bvh_and_clip_files(wave_clip_path: Path) -> None:
    document = json.loads(_run("info", str(SINUSOIDAL), "--json").stdout)
    assert document["kind"] == "bvh" and document["nodes"] == 4
    assert document["animations"][0]["name"] == "sinusoidal"
    clip = json.loads(_run("info", str(wave_clip_path), "--json").stdout)
    assert clip["kind"] == "clip" and clip["channels"] == 5
    assert {t["path"] for t in clip["tracks"]} == {"translation", "rotation", "blink", "scale"}


CUBE = SAMPLES / "gltf" / "AnimatedCube" / "glTF" / "AnimatedCube.gltf"  # external PNG textures
DUCK = SAMPLES / "gltf" / "Duck" / "glTF-Binary" / "Duck.glb"  # a PNG in a bufferView


def _refuse_decoding(monkeypatch: pytest.MonkeyPatch) -> None:
    """Make decoding any image's pixels fail the test (Pillow decodes in ``load``; opening
    reads only the header)."""
    from PIL import Image, ImageFile

    def refuse(*_: object) -> None:
        raise AssertionError("player info decoded an image's pixels")

    monkeypatch.setattr(Image.Image, "load", refuse)
    monkeypatch.setattr(ImageFile.ImageFile, "load", refuse)


@pytest.mark.parametrize(
    ("path", "expected"),
    [
        (
            CUBE,
            f"{CUBE} (gltf)\n  1 nodes, 1 meshes, 1 primitives, 0 skins\n"
            "  animation 'animation_AnimatedCube': 2 s, 1 channels, LINEAR\n",
        ),
        (DUCK, f"{DUCK} (glb)\n  3 nodes, 1 meshes, 1 primitives, 0 skins\n"),
    ],
    ids=["external PNG", "PNG in the GLB"],
)
def test_info_decodes_no_texture_pixels(
    path: Path, expected: str, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture
) -> None:
    """info reports structure, but it decoded every texture (an 8192 x 8192 PNG: 3 s, 1.2 GB);
    it prints the same without decoding any."""
    _refuse_decoding(monkeypatch)
    assert main(["info", str(path)]) == 0
    assert capsys.readouterr().out == expected
    assert main(["info", str(DUCK), "--json"]) == 0
    assert json.loads(capsys.readouterr().out) == {
        "file": str(DUCK),
        "kind": "glb",
        "nodes": 3,
        "meshes": 1,
        "primitives": 1,
        "skins": 0,
        "skipped_primitives": [],
        "animations": [],
    }


def test_info_still_checks_images_and_textures(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture
) -> None:
    """Without decoding, info refuses what loading refuses from an image's header (the pixel
    budget) and a texture its primitive has no UVs for."""
    from player.loaders.gltf import materials

    _refuse_decoding(monkeypatch)
    monkeypatch.setattr(materials, "MAX_IMAGE_PIXELS", 1000)
    assert main(["info", str(DUCK)]) == 2
    error = capsys.readouterr().err
    # The file and image once: the budget's error had been wrapped as "cannot decode the image".
    assert error == f"player: error: {DUCK}: images[0]: the file's images add up to more than 1000 pixels\n"
    monkeypatch.undo()
    _refuse_decoding(monkeypatch)
    for name in ("AnimatedCube.bin", "AnimatedCube_BaseColor.png", "AnimatedCube_MetallicRoughness.png"):
        (tmp_path / name).write_bytes((CUBE.parent / name).read_bytes())
    document = json.loads(CUBE.read_text())
    del document["meshes"][0]["primitives"][0]["attributes"]["TEXCOORD_0"]
    path = tmp_path / "no_uvs.gltf"
    path.write_text(json.dumps(document))
    assert main(["info", str(path)]) == 2
    error = capsys.readouterr().err
    assert error.count("\n") == 1 and str(path) in error and "has no TEXCOORD_0" in error


def _trs(translation: list, rotation: list, scale: list) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    matrix = np.eye(4)
    matrix[:3, :3] = Rotation.from_quat(rotation).as_matrix() * np.array(scale)
    matrix[:3, 3] = translation
    return matrix


@pytest.mark.parametrize("path", [FOX, SINUSOIDAL, RIGGED])
def test_sample_model_nodes_and_world_matrices(path: Path) -> None:
    """RiggedSimple's nodes carry matrices: their TRS is the matrix's decomposition (it was
    printed as identity)."""
    times = ["0", "0.31", "0.5", "5.0"]
    result = _run("sample", str(path), "--at", *times, "--world")
    assert result.returncode == 0, result.stderr
    document = json.loads(result.stdout)
    model = player.load_model(path)
    clip = model.clip()
    assert document["clip"] == clip.name and document["times"] == [float(t) for t in times]
    nodes = document["nodes"]
    assert [n["name"] for n in nodes] == list(model.skeleton.names)
    for track in clip.tracks:  # animated values are the clip's
        node = nodes[model.skeleton.index(track.target)]
        np.testing.assert_allclose(
            node[track.path], track.channel.evaluate(np.array(document["times"])), atol=1e-12
        )
    for node in nodes:  # world = parent world x local TRS, composed independently here
        parent = model.skeleton.parents[node["index"]]
        for k in range(len(times)):
            local = _trs(node["translation"][k], node["rotation"][k], node["scale"][k])
            expected = local if parent < 0 else np.array(nodes[parent]["world"][k]) @ local
            np.testing.assert_allclose(node["world"][k], expected, atol=1e-9)


def test_sample_refuses_world_transforms_that_overflow(tmp_path: Path) -> None:
    """A root moved to 5e307 with a child 1.5e308 further: the world printed Infinity and NaN,
    which is not JSON, with exit 0."""
    bvh = tmp_path / "far.bvh"
    bvh.write_text(
        "HIERARCHY\nROOT hips\n{\n OFFSET 0 0 0\n CHANNELS 3 Xposition Yposition Zposition\n"
        " JOINT knee\n {\n  OFFSET 0 1.5e308 0\n  CHANNELS 1 Xrotation\n"
        "  End Site\n  {\n   OFFSET 0 1 0\n  }\n"
        " }\n}\nMOTION\nFrames: 2\nFrame Time: 0.5\n0 5e307 0 0\n0 5e307 0 0\n"
    )
    assert _run("sample", str(bvh), "--at", "0").returncode == 0  # the local transforms are fine
    result = _run("sample", str(bvh), "--at", "0", "0.25", "--world")
    assert result.returncode == 2 and result.stdout == ""
    assert (
        result.stderr
        == f"player: error: {bvh}: at t = 0 the world transform of node 1 ('knee') overflows float64\n"
    )


def test_model_errors() -> None:
    missing_clip = _run("sample", str(FOX), "--clip", "Dance", "--at", "0")
    assert missing_clip.returncode == 2 and "Survey, Walk, Run" in missing_clip.stderr
    unsupported = _run("info", str(SAMPLES / "MANIFEST.md"))
    assert unsupported.returncode == 2 and "unsupported file type" in unsupported.stderr


WALK = SAMPLES / "bvh" / "AV_8Walk_Meredith_HVHA_Rep1.bvh"


def test_fit_writes_a_clip_within_tolerance_and_prints_statistics(tmp_path: Path) -> None:
    from player.maths import quaternion as quat

    out, picture = tmp_path / "fit.clip.json", tmp_path / "fit.png"
    result = _run(
        "fit",
        str(SINUSOIDAL),
        "--tol",
        "0.05",
        "--angle-tol",
        "0.2",
        "--out",
        str(out),
        "--json",
        "--plot",
        str(picture),
    )
    assert result.returncode == 0, result.stderr
    report = json.loads(result.stdout)
    raw = player.load_model(SINUSOIDAL).clip()
    fitted = player.load_clip(out)
    assert report["totals"]["raw_samples"] == sum(t.channel.key_count for t in raw.tracks)
    assert report["totals"]["keys"] == sum(t.channel.key_count for t in fitted.tracks)
    for track in raw.tracks:  # re-measured here, independently of the fitter's own report
        times = track.channel.times
        expected = track.channel.evaluate(times)
        got = fitted.track(track.target, track.path).channel.evaluate(times)
        if track.path == "rotation":
            assert np.degrees(quat.angle_between(got, expected)).max() <= 0.2
        else:
            assert np.linalg.norm(got - expected, axis=-1).max() <= 0.05
    assert picture.stat().st_size > 10_000


class ClosedStream:
    """stderr on a terminal that has gone (its window closed): every write fails."""

    def isatty(self) -> bool:
        return True

    def write(self, text: str) -> int:
        raise OSError(9, "Bad file descriptor")

    def flush(self) -> None:
        raise OSError(9, "Bad file descriptor")


@pytest.mark.parametrize("stderr", [ClosedStream(), None])
def test_fit_with_a_stderr_that_takes_no_bar_still_fits(
    stderr: object,
    wave_clip_path: Path,
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture,
) -> None:
    """On a terminal that had gone, a fit that ran past the bar's delay had failed on the bar's
    first write (exit status 1, nothing written); without a stderr (None, ``2>&-``) likewise."""
    monkeypatch.setattr("player.apps.cli.FIT_PROGRESS_DELAY", 0.0)  # the bar at once
    monkeypatch.setattr(sys, "stderr", stderr)
    out = tmp_path / "fitted.clip.json"
    assert main(["fit", str(wave_clip_path), "--out", str(out), "--json"]) == 0
    assert out.exists() and json.loads(capsys.readouterr().out)["totals"]["keys"] > 0


@pytest.mark.parametrize("stderr", [ClosedStream(), None])
def test_render_with_a_stderr_that_takes_no_bar_still_renders(
    stderr: object, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture
) -> None:
    """``player render --frames 0:3 ... 2>&-`` had exited 1 with nothing written, and so had a
    render whose terminal had gone: the frames' bar failed on its first write, as fit's did (one
    ``progress.progress_bar`` serves both)."""
    monkeypatch.setattr(sys, "stderr", stderr)
    out = tmp_path / "three.gif"
    assert main(["render", "--frames", "0:3", "--size", "64x48", "--out", str(out)]) == 0
    assert out.stat().st_size > 0 and "wrote 3 frames" in capsys.readouterr().out


def test_the_warm_up_notice_on_a_terminal_that_has_gone_stops_nothing(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture
) -> None:
    """On a terminal, a first run says that it compiles, from a timer thread; a terminal that
    had gone made that write raise there (a thread's traceback; CI's fresh install showed it)."""
    import threading

    said = []

    def warm_up(notify: Callable[[str], None] | None = None) -> None:
        assert notify is not None  # stderr is a terminal: the notice is asked for
        thread = threading.Thread(target=notify, args=("compiling the loops",))
        thread.start()
        thread.join()
        said.append(True)

    monkeypatch.setattr("player.apps.cli.warm_up", warm_up)
    monkeypatch.setattr(sys, "stderr", ClosedStream())
    out = tmp_path / "one.png"
    assert main(["render", "--size", "32x24", "--out", str(out)]) == 0
    assert said and out.stat().st_size > 0 and "wrote 1 frame" in capsys.readouterr().out


def test_render_draws_its_bar_on_a_terminal_only(tmp_path: Path) -> None:
    """A sequence's progress bar goes to a terminal; in a pipe or a log, where its redraws had
    come out as lines of their own, stderr stays empty, as with ``--quiet``."""
    out = tmp_path / "three.gif"
    command = ["render", "--frames", "0:3", "--size", "64x48", "--out", str(out)]
    status, stdout, terminal = _run_on_a_terminal(*command)
    assert status == 0 and "wrote 3 frames" in stdout
    assert "render:" in terminal and "/3 [" in terminal, terminal[-300:]
    piped = _run(*command, "--force")
    assert piped.returncode == 0 and piped.stderr == "" and "wrote 3 frames" in piped.stdout
    status, _, terminal = _run_on_a_terminal(*command, "--force", "--quiet")
    assert (status, _drawn(terminal)) == (0, "")


def test_fit_text_report_and_bake(tmp_path: Path) -> None:
    fitted = tmp_path / "walk.clip.json"
    result = _run("fit", str(WALK), "--out", str(fitted))
    assert result.returncode == 0, result.stderr
    assert "total" in result.stdout and "Hips.rotation" in result.stdout
    # The walk's fit takes seconds: a progress bar in raw samples on a terminal's stderr; none
    # in a pipe (its redraws would come out as lines), none with --quiet.
    assert result.stderr == ""
    raw = sum(len(raw_samples(track.channel)[0]) for track in player.load_model(WALK).clip().tracks)
    status, stdout, terminal = _run_on_a_terminal("fit", str(WALK), "--out", str(fitted), "--force")
    assert status == 0 and stdout == result.stdout
    drawn = _drawn(terminal)
    assert f"/{raw} [" in drawn and drawn.lstrip().startswith("fit:"), terminal[:200]
    quiet = ("fit", str(WALK), "--out", str(fitted), "--force", "--quiet")
    status, stdout, terminal = _run_on_a_terminal(*quiet)
    assert (status, stdout, _drawn(terminal)) == (0, result.stdout, "")
    baked = tmp_path / "baked.clip.json"
    result = _run("bake", str(fitted), "--fps", "30", "--out", str(baked))
    assert result.returncode == 0, result.stderr
    source, again = player.load_clip(fitted), player.load_clip(baked)
    hips = again.track("Hips", "rotation").channel
    assert hips.interpolation == "slerp"
    np.testing.assert_allclose(np.diff(hips.times)[:-1], 1 / 30, atol=1e-9)
    np.testing.assert_allclose(
        hips.values, source.track("Hips", "rotation").channel.evaluate(hips.times), atol=1e-12
    )


@pytest.mark.parametrize(
    "arguments",
    [
        ["fit", str(SINUSOIDAL), "--tol", "0", "--out", "x.json"],
        ["fit", str(SINUSOIDAL), "--angle-tol", "nan", "--out", "x.json"],
        ["bake", str(SINUSOIDAL), "--fps", "-3", "--out", "x.json"],
        ["fit", str(SINUSOIDAL)],
    ],
)
def test_fit_and_bake_argument_errors(arguments: list[str]) -> None:
    result = _run(*arguments)
    assert result.returncode == 2 and len(result.stderr.strip().splitlines()) == 1


def test_malformed_models_exit_2_with_one_line(tmp_path: Path) -> None:
    truncated = tmp_path / "Fox.glb"
    truncated.write_bytes(FOX.read_bytes()[:5000])
    bad_bvh = tmp_path / "bad.bvh"
    lines = SINUSOIDAL.read_text().splitlines()
    bad_bvh.write_text("\n".join([*lines[:-1], lines[-1] + " 1.0"]) + "\n")  # one value too many
    for path, needle in ((truncated, "Fox.glb"), (bad_bvh, "line")):
        for command in (["info", str(path)], ["sample", str(path), "--at", "0"]):
            result = _run(*command)
            assert result.returncode == 2, result.stdout
            lines_out = result.stderr.strip().splitlines()
            assert len(lines_out) == 1 and needle in lines_out[0] and "Traceback" not in result.stderr
