"""Fixtures of the studies' tests: the project's SSP built privately, and study files written on the fly."""

from __future__ import annotations

from pathlib import Path

import pytest

from fmus.fmu_build.builder import components
from orchestrator.project_ssp import build_project_ssp


@pytest.fixture(scope="session")
def project_ssp(project_fmu, tmp_path_factory) -> Path:
    """build/nao_kick.ssp as `naokick build` writes it, into a private folder (others build into build/)."""
    fmus = {name: project_fmu(name) for name in components()}
    folder = tmp_path_factory.mktemp("studies_ssp")
    return build_project_ssp(folder / "nao_kick.ssp", fmu_dir=fmus["nao_plant"].parent)[0]


def write_study(folder: Path, text: str, name: str = "study.toml") -> Path:
    path = folder / name
    path.write_text(text)
    return path
