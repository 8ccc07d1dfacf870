"""build/nao_kick.ssp: what goes in, when it is rewritten, a clear error for a missing FMU."""

from __future__ import annotations

import os
import zipfile
from pathlib import Path

import pytest

from orchestrator.errors import UserError
from orchestrator.project_ssp import build_project_ssp
from ssp import generate

SSP = Path(generate.__file__).parent
FMUS = ["arm_passthrough", "balance_controller", "kick_generator", "nao_plant", "pid_antiwindup", "push_source",
        "torque_model"]


@pytest.fixture
def fmu_dir(tmp_path):
    """Stand-ins for the built FMUs (the archive only copies them)."""
    folder = tmp_path / "fmus"
    folder.mkdir()
    for name in FMUS:
        (folder / f"{name}.fmu").write_bytes(f"stand-in for {name}".encode())
    return folder


def test_the_archive_holds_the_ssds_the_parameter_sets_and_the_fmus(tmp_path, fmu_dir):
    path, written = build_project_ssp(tmp_path / "nao_kick.ssp", fmu_dir=fmu_dir)
    assert written
    with zipfile.ZipFile(path) as z:
        names = set(z.namelist())
        assert z.read("resources/nao_plant.fmu") == b"stand-in for nao_plant"
        assert z.read("SystemStructure.ssd") == (SSP / "SystemStructure.ssd").read_bytes()
    assert names == ({"SystemStructure.ssd", "arm_passthrough.ssd", "push.ssd", "balance.ssd", "balance_push.ssd"}
                     | {f"resources/{n}.fmu" for n in FMUS}
                     | {p.relative_to(SSP).as_posix() for p in SSP.glob("parameters/**/*.ssv")})


def test_it_is_rewritten_only_when_a_member_is_newer(tmp_path, fmu_dir):
    target = tmp_path / "nao_kick.ssp"
    first = build_project_ssp(target, fmu_dir=fmu_dir)[0].read_bytes()
    assert build_project_ssp(target, fmu_dir=fmu_dir)[1] is False
    later = target.stat().st_mtime + 10
    os.utime(fmu_dir / "torque_model.fmu", (later, later))
    assert build_project_ssp(target, fmu_dir=fmu_dir)[1] is True
    assert target.read_bytes() == first             # same members, same bytes


def test_a_missing_fmu_names_the_component(tmp_path, fmu_dir):
    (fmu_dir / "torque_model.fmu").unlink()
    with pytest.raises(UserError, match=r'SystemStructure.ssd:\d+: <ssd:Component name="torque_model".*'
                                        r'torque_model.fmu is not built'):
        build_project_ssp(tmp_path / "nao_kick.ssp", fmu_dir=fmu_dir)
