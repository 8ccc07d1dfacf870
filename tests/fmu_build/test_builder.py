"""The FMU builder: validation, layout, up-to-date skipping, clash-free module names."""

import json
import sys
import zipfile
from pathlib import Path

import pytest
from fmpy.validation import validate_fmu
from lxml import etree

from fmus.fmu_build import builder
from tests.conftest import make_echo_package
from tests.fmi_harness import Instance, LoadedFmu


def test_echo_fmu_validates_without_problems(echo_fmu):
    assert validate_fmu(str(echo_fmu)) == []


def test_model_description_has_units_descriptions_and_initial_unknowns(echo_fmu):
    with zipfile.ZipFile(echo_fmu) as z:
        root = etree.fromstring(z.read("modelDescription.xml"))
    units = {u.get("name") for u in root.iterfind("UnitDefinitions/Unit")}
    assert {"m", "1"} <= units
    variables = root.findall("ModelVariables/ScalarVariable")
    assert all(v.get("description") for v in variables)
    u = next(v for v in variables if v.get("name") == "u")
    assert (u.find("Real").get("unit"), u.find("Real").get("min"), u.find("Real").get("max")) == ("m", "-10.0", "10.0")
    outputs = [i for i, v in enumerate(variables, 1) if v.get("causality") == "output"]
    initial = [int(e.get("index")) for e in root.iterfind("ModelStructure/InitialUnknowns/Unknown")]
    assert initial == outputs
    cs = root.find("CoSimulation")
    assert cs.get("canGetAndSetFMUstate") == "true"
    assert cs.get("canHandleVariableCommunicationStepSize") == "false"
    assert root.find("DefaultExperiment").get("stepSize") == "0.01"


def test_resources_layout(echo_fmu):
    with zipfile.ZipFile(echo_fmu) as z:
        names = set(z.namelist())
        info = json.loads(z.read("resources/build_info.json"))
        module = z.read("resources/slavemodule.txt").decode()
        requirements = z.read("resources/requirements.txt").decode()
    assert module == f"echo_{info['digest']}"
    assert f"resources/{module}.py" in names
    assert f"resources/{info['package']}/echo/fmu.py" in names
    assert f"resources/{info['package']}/fmu_runtime/slave.py" in names
    assert "resources/pythonfmu/fmi2slave.py" in names
    assert {"binaries/linux64/echo.so", "binaries/linux64/echo_pythonfmu.so", "binaries/win64/echo.dll"} <= names
    assert info["status_shim"] is True
    assert requirements.split() == [], "the echo FMU needs nothing beyond the standard library"


def test_rebuild_is_skipped_when_up_to_date_and_redone_on_change(tmp_path, monkeypatch):
    package = make_echo_package(tmp_path / "src", "echo_pkg_skip")
    monkeypatch.syspath_prepend(str(tmp_path / "src"))
    out = tmp_path / "fmus"
    first = builder.build_fmu("echo", out, package_root=package, package_name=package.name)
    again = builder.build_fmu("echo", out, package_root=package, package_name=package.name)
    assert first.rebuilt and not again.rebuilt and again.digest == first.digest
    source = package / "echo" / "fmu.py"
    source.write_text(source.read_text() + "\n# a change\n")
    changed = builder.build_fmu("echo", out, package_root=package, package_name=package.name)
    assert changed.rebuilt and changed.digest != first.digest


def test_two_builds_of_one_fmu_keep_their_own_code_in_one_process(tmp_path, monkeypatch):
    """pythonfmu imports every FMU into one interpreter: names must never clash."""
    paths = []
    for variant in (1.0, 2.0):
        src = tmp_path / f"src{variant:.0f}"
        package = make_echo_package(src, f"echo_pkg_v{variant:.0f}", variant=variant)
        monkeypatch.syspath_prepend(str(src))
        paths.append(builder.build_fmu("echo", tmp_path / f"out{variant:.0f}", package_root=package,
                                       package_name=package.name).path)
    instances = [Instance(LoadedFmu.load(p), f"v{i}").initialize() for i, p in enumerate(paths)]
    for inst in instances:
        inst.slave.doStep(0.0, 0.01)
    assert [inst.get("variant")[0] for inst in instances] == [1.0, 2.0]


def test_instances_of_one_fmu_leave_its_folder_on_sys_path_once(echo_fmu, tmp_path):
    """pythonfmu puts the resources folder in front of sys.path at every fmi2Instantiate; the slave module
    drops the repeat, so a host that instantiates an FMU a thousand times does not get a thousand entries."""
    fmu = LoadedFmu.load(echo_fmu, tmp_path / "unzipped")
    resources = str(Path(fmu.directory) / "resources")
    for k in range(4):
        instance = Instance(fmu, f"again{k}").initialize()
        instance.slave.doStep(0.0, 0.01)
        instance.slave.freeInstance()
    assert sys.path.count(resources) == 1


def test_unknown_component_is_a_clear_error(tmp_path):
    with pytest.raises(builder.BuildError, match="unknown FMU"):
        builder.build_all(tmp_path, only=["no_such_fmu"])


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the shim is built on Linux")
def test_status_shim_compiles_warning_free(tmp_path):
    assert builder.compile_status_shim(tmp_path).exists()


def test_not_bundled_tools_stay_out_of_the_fmu(project_fmu):
    with zipfile.ZipFile(project_fmu("kick_generator")) as z:
        names = z.namelist()
    assert any(n.endswith("/kick_generator/core.py") for n in names)
    assert not any(n.endswith("/kick_generator/timeline_figure.py") for n in names)


def test_not_bundled_must_name_existing_files(tmp_path, monkeypatch):
    package = make_echo_package(tmp_path / "src", "echo_pkg_excl")
    source = package / "echo" / "fmu.py"
    source.write_text(source.read_text().replace('    description = "Test FMU: y = gain * u."',
                                                 '    description = "Test FMU: y = gain * u."\n'
                                                 '    not_bundled = ("no_such_tool.py",)'))
    monkeypatch.syspath_prepend(str(tmp_path / "src"))
    with pytest.raises(builder.BuildError, match="not_bundled names files that do not exist"):
        builder.build_fmu("echo", tmp_path / "out", package_root=package, package_name=package.name)
