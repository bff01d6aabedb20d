"""The ``player`` command line run in a child process with a signal sent to itself at a chosen
point, the way a real Ctrl-C or SIGTERM lands there by chance."""

from __future__ import annotations

import signal
import subprocess
import sys

#: Exit status and the one stderr line for each signal.
STOPPED = {signal.SIGINT: (130, "player: interrupted"), signal.SIGTERM: (143, "player: terminated")}

#: The signal comes in the first call (with ``nth=``, the nth) of ``__MODULE__.__PATH__``,
#: replaced by a function of that module (``_moderngl``'s are the callbacks moderngl's C code
#: makes): as it begins, or with ``after=True`` as it returns.
AT_FIRST_CALL = """
import importlib, os, sys
module = importlib.import_module(__MODULE__)
*owners, attribute = __PATH__.split(".")
owner = module
for name in owners:
    owner = getattr(owner, name)
scope = {**vars(module), "original": getattr(owner, attribute), "fired": [], "os": os, "calls": []}
exec(
    "def replaced(*args, **kwargs):\\n"
    "    calls.append(True)\\n"
    "    if fired or __AFTER__ or len(calls) < __NTH__:\\n"
    "        result = original(*args, **kwargs)\\n"
    "    if not fired and len(calls) >= __NTH__:\\n"
    "        fired.append(True)\\n"
    "        os.kill(os.getpid(), __SENT__)  # the handler runs at the next line\\n"
    "        if not __AFTER__:\\n"
    "            result = original(*args, **kwargs)\\n"
    "    return result\\n",
    scope,
)
setattr(owner, attribute, scope["replaced"])
"""

#: The signal comes while ``subprocess.Popen`` waits for ffmpeg's exec (the MP4 sink starting
#: its encoder); at exit the child prints whether a child process of its own is left.
WHILE_FFMPEG_STARTS = """
import atexit, os, subprocess, sys, types
proxy = types.ModuleType("os")
proxy.__dict__.update(vars(os))
def read(descriptor, size):
    names, frame = set(), sys._getframe(1)
    while frame is not None:
        names.add(frame.f_code.co_name)
        frame = frame.f_back
    if {"_execute_child", "write_frames"} <= names and not proxy.fired:
        proxy.fired = True
        os.kill(os.getpid(), __SENT__)
    return os.read(descriptor, size)
proxy.read, proxy.fired = read, False
subprocess.os = proxy
def children():
    try:
        print("a child is left:", os.waitpid(-1, os.WNOHANG))
    except ChildProcessError:
        print("no child is left")
atexit.register(children)
"""

#: The signal comes halfway through the second frame written to ffmpeg's stdin (by
#: imageio-ffmpeg), as it lands while a big frame goes through the pipe.
HALFWAY_THROUGH_A_FRAME = """
import os, subprocess, sys, types, imageio_ffmpeg._io
class Halves:
    def __init__(self, stream):
        self.stream, self.writes = stream, 0
    def write(self, data):
        self.writes += 1
        if self.writes != 2:
            return self.stream.write(data)
        self.stream.write(data[: len(data) // 2])
        self.stream.flush()
        os.kill(os.getpid(), __SENT__)  # the handler runs at the next line
        return self.stream.write(data[len(data) // 2 :])
    def __getattr__(self, name):
        return getattr(self.stream, name)
def popen(*args, **kwargs):
    process = subprocess.Popen(*args, **kwargs)
    process.stdin = Halves(process.stdin)
    return process
proxy = types.ModuleType("subprocess")
proxy.__dict__.update(vars(subprocess))
proxy.Popen = popen
imageio_ffmpeg._io.subprocess = proxy
"""

#: The signal comes twice from ffmpeg's child process before its exec, which then never comes
#: (it exits): ``subprocess.Popen`` waits for it forever, as when a fork hangs (imageio-ffmpeg #58).
TWICE_WHILE_FFMPEG_HANGS = """
import os, sys, time, imageio_ffmpeg._utils
def hang():
    os.close(2)  # the test's stderr pipe: it ends when the command does
    os.kill(os.getppid(), __SENT__)
    time.sleep(0.5)
    os.kill(os.getppid(), __SENT__)
    time.sleep(200)  # longer than run_signalled's timeout: only breaking the hang ends the run
    os._exit(1)
imageio_ffmpeg._utils.os = type(sys)("os")
imageio_ffmpeg._utils.os.__dict__.update({**vars(os), "setpgrp": hang})
"""

#: The library used directly (Python's own Ctrl-C handler in place): three frames of the
#: built-in scene rendered into the MP4 ``__OUT__``; a ``KeyboardInterrupt`` is printed.
LIBRARY_RENDER = """
import numpy as np
from player.apps.render import render_images
from player.rendering.output import open_sink
from player.rendering.scene_stage import stage_from_file
try:
    with open_sink(__OUT__, 30.0, 3) as sink:
        for image in render_images(stage_from_file(None), np.arange(3) / 30.0, (64, 48), 0):
            sink.write(image)
except KeyboardInterrupt:
    print("KeyboardInterrupt")
"""

#: The command line run to its end, then the signal, while the process exits.
AFTER_THE_COMMAND = """
import os, time
from player.apps.launch import main
status = main(__ARGUMENTS__)
os.kill(os.getpid(), __SENT__)
time.sleep(0.2)
sys.exit(status)
"""

#: How the child runs the command line after its preparations.
COMMAND_LINE = """
from player.apps.launch import main
sys.exit(main(__ARGUMENTS__))
"""


def run_signalled(
    script: str, sent: int, arguments: list[str], then: str = COMMAND_LINE, **names: str
) -> subprocess.CompletedProcess[str]:
    """Run ``script`` (``AT_FIRST_CALL`` with ``module=`` and ``path=``, or another above) and
    ``then`` (the command line ``arguments``, or code of its own) with signal ``sent``."""
    script += then
    names = {"SENT": str(int(sent)), "ARGUMENTS": repr(arguments), "AFTER": "False", "NTH": "1"} | {
        name.upper(): repr(value) for name, value in names.items()
    }
    for name, value in names.items():
        script = script.replace(f"__{name}__", value)
    assert "__" + "MODULE" not in script and "__" + "PATH" not in script, "module= and path= are needed"
    return subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)


def assert_stopped(done: subprocess.CompletedProcess[str], sent: int) -> None:
    """The command ended as ``sent`` asks: its exit status and its one line on stderr."""
    status, line = STOPPED[sent]
    assert done.returncode == status and done.stderr.strip() == line, (done.returncode, done.stderr)
