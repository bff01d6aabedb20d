"""The ``player`` command line run in a child process with a signal sent to itself at a chosen
point, the way a real Ctrl-C or SIGTERM lands there by chance."""

from __future__ import annotations

import signal
import subprocess
import sys

#: Exit status and the one stderr line for each signal.
STOPPED = {signal.SIGINT: (130, "player: interrupted"), signal.SIGTERM: (143, "player: terminated")}

#: The signal comes in moderngl's code: the first call of ``__MODULE__.__PATH__``, replaced by
#: a function of that module (``_moderngl``'s are the callbacks moderngl's C code makes).
IN_MODERNGL = """
import importlib, os, sys
from player.apps.launch import main
module = importlib.import_module(__MODULE__)
*owners, attribute = __PATH__.split(".")
owner = module
for name in owners:
    owner = getattr(owner, name)
scope = {**vars(module), "original": getattr(owner, attribute), "fired": [], "os": os}
exec(
    "def replaced(*args, **kwargs):\\n"
    "    if not fired:\\n"
    "        fired.append(True)\\n"
    "        os.kill(os.getpid(), __SENT__)  # the handler runs at the next line\\n"
    "    return original(*args, **kwargs)\\n",
    scope,
)
setattr(owner, attribute, scope["replaced"])
sys.exit(main(__ARGUMENTS__))
"""

#: The signal comes while ``subprocess.Popen`` waits for ffmpeg's exec (the MP4 sink starting
#: its encoder); at exit the child prints whether a child process of its own is left.
WHILE_FFMPEG_STARTS = """
import atexit, os, subprocess, sys, types
from player.apps.launch import main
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
sys.exit(main(__ARGUMENTS__))
"""


def run_signalled(
    script: str, sent: int, arguments: list[str], **names: str
) -> subprocess.CompletedProcess[str]:
    """Run ``script`` (``IN_MODERNGL`` with ``module=`` and ``path=``, or ``WHILE_FFMPEG_STARTS``)
    for the command line ``arguments`` with signal ``sent``."""
    names = {"SENT": str(int(sent)), "ARGUMENTS": repr(arguments)} | {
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
