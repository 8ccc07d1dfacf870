"""The Python an FMU's code runs in, as a host that is not Python needs to know it.

The FMUs are pythonfmu FMUs: their binary runs the Python slave in the importing process. A host
that is not Python (the ecos command line, fmusim, OMSimulator, MATLAB/Simulink) has no Python
runtime of its own, and an interpreter started inside it needs three things from the Python that
has the FMUs' packages:

- its shared libpython (pythonfmu's export library does not link one);
- its whole `sys.path` (as PYTHONPATH): such an interpreter reads no `.pth` files of
  site-packages, and Pinocchio (`pin`, a cmeel package) is importable only through one;
- its home, `sys.base_prefix` (as PYTHONHOME): without it the interpreter looks for a `python3`
  on the host's PATH and takes that one's standard library, e.g. /usr/bin/python3's 3.11.2 under a
  pyenv 3.11.7 (measured).

The builder records these facts of the Python it builds with in every FMU
(`resources/python_runtime.txt`, `runtime_record`), for the status shim, which loads that Python
when the host has none; `naokick host-env` prints them as a shell's environment for other Pythons.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

RUNTIME_RECORD = "resources/python_runtime.txt"

# Run in the Python whose packages the FMUs use: what a host needs to know about it.
_PROBE = r"""
import json, sys, sysconfig
v = sysconfig.get_config_var
print(json.dumps({"executable": sys.executable, "version": sys.version.split()[0], "platform": sys.platform,
                  "sys_path": sys.path, "base_prefix": sys.base_prefix, "base_exec_prefix": sys.base_exec_prefix,
                  "LIBDIR": v("LIBDIR"), "LIBPL": v("LIBPL"), "MULTIARCH": v("MULTIARCH"),
                  "INSTSONAME": v("INSTSONAME"), "LDLIBRARY": v("LDLIBRARY"), "Py_ENABLE_SHARED": v("Py_ENABLE_SHARED")}))
"""


class PythonRuntimeError(Exception):
    """An interpreter that does not run, or has no shared libpython; the message says which and why."""


@dataclass(frozen=True)
class HostEnvironment:
    python: str                     # the interpreter the values are for
    version: str
    libpython: Path                 # for LD_PRELOAD
    python_path: tuple[str, ...]    # for PYTHONPATH, in sys.path order
    left_out: tuple[str, ...] = ()  # sys.path entries not on disk

    @property
    def variables(self) -> dict[str, str]:
        return {"LD_PRELOAD": str(self.libpython), "PYTHONPATH": os.pathsep.join(self.python_path)}

    def as_dict(self) -> dict:
        return {"python": self.python, "version": self.version, **self.variables,
                "sys_path": list(self.python_path), "left_out": list(self.left_out)}


def probe(python: str | os.PathLike = sys.executable) -> dict:
    """Facts about `python` (run in a fresh process of it, from a neutral folder)."""
    try:
        done = subprocess.run([os.fspath(python), "-c", _PROBE], capture_output=True, text=True, cwd="/",
                              timeout=60)
    except OSError as error:
        raise PythonRuntimeError(f"{python}: cannot run it as a Python interpreter ({error.strerror})") from None
    if done.returncode != 0:
        raise PythonRuntimeError(f"{python}: not a working Python interpreter:\n{done.stderr.strip()}")
    try:
        return json.loads(done.stdout)
    except ValueError:
        raise PythonRuntimeError(f"{python}: did not answer like a Python interpreter: {done.stdout[:200]!r}") \
            from None


def find_libpython(facts: dict) -> Path:
    """The shared libpython of the probed interpreter, or a PythonRuntimeError saying why there is none."""
    if facts["platform"] != "linux":
        raise PythonRuntimeError(f"{facts['executable']}: host-env knows Linux hosts (LD_PRELOAD) only, "
                                 f"not {facts['platform']!r}")
    names = [n for n in (facts["INSTSONAME"], facts["LDLIBRARY"]) if n and ".so" in n]
    names += [f"libpython{'.'.join(facts['version'].split('.')[:2])}.so.1.0"]
    folders = [facts["LIBDIR"], facts["LIBPL"], os.path.join(facts["base_prefix"], "lib")]
    if facts["LIBDIR"] and facts["MULTIARCH"]:
        folders.insert(1, os.path.join(facts["LIBDIR"], facts["MULTIARCH"]))
    tried = []
    for folder in filter(None, dict.fromkeys(folders)):
        for name in dict.fromkeys(names):
            path = Path(folder) / name
            tried.append(str(path))
            if path.is_file():
                return path
    shared = "was built with" if facts["Py_ENABLE_SHARED"] else "was built without"
    raise PythonRuntimeError(
        f"{facts['executable']} (Python {facts['version']}) {shared} --enable-shared and no shared libpython was "
        f"found (tried {', '.join(tried)}); a host that is not Python needs one: use a Python built with "
        f"--enable-shared (pyenv: PYTHON_CONFIGURE_OPTS=--enable-shared) or install the distribution's libpython "
        f"package (Debian: libpython{facts['version'][:4]})")


def importable_path(facts: dict) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """(the probed sys.path entries on disk, those not on disk, e.g. setuptools' editable-install hook,
    which means nothing without its .pth)."""
    entries = [p for p in facts["sys_path"] if p]             # '' is the folder the probe ran in
    kept = tuple(p for p in entries if os.path.exists(p))
    return kept, tuple(p for p in entries if p not in kept)


def home_of(facts: dict) -> str:
    """PYTHONHOME for the probed interpreter: its prefix, and its exec prefix after ':' if that differs."""
    prefix, exec_prefix = facts["base_prefix"], facts.get("base_exec_prefix", facts["base_prefix"])
    return prefix if exec_prefix == prefix else f"{prefix}{os.pathsep}{exec_prefix}"


def host_environment(python: str | os.PathLike = sys.executable) -> HostEnvironment:
    facts = probe(python)
    kept, left_out = importable_path(facts)
    return HostEnvironment(facts["executable"], facts["version"], find_libpython(facts), kept, left_out)


# --- resources/python_runtime.txt -----------------------------------------------------------------------
RECORD_HEADER = """\
# The Python this FMU was built for. Its status shim (binaries/linux64/<model>.so) reads this file when
# the host process has no Python runtime of its own (a host that is not Python: the ecos command line,
# fmusim, ...): it loads `libpython`, and Python starts with PYTHONHOME=`home` and PYTHONPATH = the
# host's own PYTHONPATH, if any, then every `path`. A host that has Python (FMPy, libcosimpy, ecospy)
# does not read it. Overrides: see "Using the FMUs in other tools" in the project's README.
# Format: one "<key> <value>" per line, the value to the end of the line; '#' starts a comment line.
#   version     the Python's version
#   executable  the interpreter the FMU was built with
#   libpython   its shared library; absent when it has none (then the host must provide one)
#   home        PYTHONHOME: its sys.base_prefix (':' sys.base_exec_prefix if that differs)
#   path        one entry of its sys.path, in order (one line each)
"""


def runtime_record(python: str | os.PathLike = sys.executable) -> str:
    """The text of resources/python_runtime.txt for `python` (made for the status shim; see RECORD_HEADER)."""
    facts = probe(python)
    kept, _ = importable_path(facts)
    try:
        libpython: Path | None = find_libpython(facts)
        missing = ""
    except PythonRuntimeError as error:
        libpython, missing = None, str(error)
    values = [("version", facts["version"]), ("executable", facts["executable"])]
    values += [("libpython", str(libpython))] if libpython is not None else []
    values += [("home", home_of(facts)), *(("path", entry) for entry in kept)]
    for key, value in values:
        if "\n" in value or "\r" in value or (key == "path" and os.pathsep in value):
            raise PythonRuntimeError(f"{facts['executable']}: its {key} {value!r} cannot be recorded for a host "
                                     f"that is not Python (a line break, or {os.pathsep!r} in a PYTHONPATH entry)")
    comment = [f"# no libpython: {' '.join(missing.split())}"] if missing else []
    return RECORD_HEADER + "".join(f"{line}\n" for line in comment + [f"{k} {v}" for k, v in values])
