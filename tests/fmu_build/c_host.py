"""The C host of the tests (c_host.c): a host that is not Python, run in a clean environment."""

from __future__ import annotations

import csv
import io
import subprocess
from pathlib import Path

from fmpy import extract, read_model_description

from fmus.fmu_build.builder import _fmi_headers

SOURCE = Path(__file__).with_name("c_host.c")
TYPES = {"Real": "real", "Integer": "integer", "Boolean": "boolean", "String": "string"}


def compile_c_host(folder: Path) -> Path:
    """c_host.c compiled into `folder` with the FMI headers FMPy ships (as the builder compiles the shim)."""
    target = folder / "c_host"
    cmd = ["cc", "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", f"-I{_fmi_headers()}", str(SOURCE),
           "-o", str(target), "-ldl"]
    done = subprocess.run(cmd, capture_output=True, text=True)
    assert done.returncode == 0, f"{' '.join(cmd)}\n{done.stderr}"
    return target


def clean_environment(home: Path, **variables: str) -> dict[str, str]:
    """What `env -i PATH=/usr/bin:/bin HOME=... TMPDIR=...` leaves, plus `variables`."""
    return {"PATH": "/usr/bin:/bin", "HOME": str(home), "TMPDIR": str(home), **variables}


def unpacked(fmu: Path, folder: Path) -> Path:
    """The FMU unpacked into folder/<its name> (once)."""
    target = folder / fmu.stem
    if not target.exists():
        extract(str(fmu), unzipdir=str(target))
    return target


def outputs(fmu_dir: Path) -> dict[str, tuple[str, int]]:
    """{output name: (c_host type, value reference)} in model-description order."""
    description = read_model_description(str(fmu_dir / "modelDescription.xml"))
    return {v.name: (TYPES[v.type], v.valueReference) for v in description.modelVariables if v.causality == "output"}


def watch_calls(variables: dict[str, tuple[str, int]]) -> list[str]:
    calls = []
    for kind in TYPES.values():
        vrs = [str(vr) for k, vr in variables.values() if k == kind]
        if vrs:
            calls.append(f"watch-{kind}={','.join(vrs)}")
    return calls


def run(host: Path, fmu_dir: Path, calls: list[str], env: dict[str, str], *options: str,
        timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run([str(host), str(fmu_dir), *options, *calls], capture_output=True, text=True, env=env,
                          cwd=env.get("HOME", "/"), timeout=timeout)


def read_rows(stdout: str, variables: dict[str, tuple[str, int]]) -> dict[str, list]:
    """The host's CSV -> {'time' or output name: values}, typed; columns named back from `variables`."""
    by_column = {f"{kind}:{vr}": name for name, (kind, vr) in variables.items()}
    rows = list(csv.reader(io.StringIO(stdout)))
    header, body = rows[0], rows[1:]
    parse = {"real": float, "integer": int, "boolean": lambda text: text == "1", "string": str}
    found = {}
    for i, column in enumerate(header):
        name = "time" if column == "time" else by_column[column]
        kind = "real" if column == "time" else column.split(":")[0]
        found[name] = [parse[kind](row[i]) for row in body]
    return found
