"""Every input of the project's FMUs declares a range, and every connection of the SSDs feeds it
from an output whose declared range lies within it: an FMU never refuses what the FMU wired
to it can give, under any legal parameters (outputs keep their declared ranges: a step that
would leave one is refused, ContractSlave._check_outputs)."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from fmpy import read_model_description

from orchestrator.ssd_reader import read_ssd
from ssp import generate

SSP = Path(generate.__file__).parent
NAMES = ("nao_plant", "kick_generator", "torque_model", "pid_antiwindup", "arm_passthrough", "push_source",
         "balance_controller")


@pytest.fixture(scope="module")
def variables(project_fmu):
    """{FMU name: {variable name: fmpy ScalarVariable}} of the built FMUs."""
    return {name: {v.name: v for v in read_model_description(str(project_fmu(name))).modelVariables}
            for name in NAMES}


def declared(variable) -> tuple[float, float]:
    return (-math.inf if variable.min is None else float(variable.min),
            math.inf if variable.max is None else float(variable.max))


def test_every_number_an_fmu_takes_declares_a_finite_range(variables):
    for fmu, found in variables.items():
        for v in found.values():
            if v.causality in ("input", "parameter") and v.type in ("Real", "Integer"):
                low, high = declared(v)
                assert math.isfinite(low) and math.isfinite(high) and low < high, (fmu, v.name)
                if v.start is not None:
                    assert low <= float(v.start) <= high, (fmu, v.name, v.start)


@pytest.mark.parametrize("ssd", ["SystemStructure.ssd", "arm_passthrough.ssd", "push.ssd", "balance.ssd",
                                 "balance_push.ssd"])
def test_every_connection_feeds_an_input_from_an_output_within_its_range(variables, ssd):
    system = read_ssd(SSP / ssd)
    fmu_of = {c.name: Path(c.source).stem for c in system.components.values()}
    checked = 0
    for connection in system.connections:
        source = variables[fmu_of[connection.start_element]][connection.start_connector]
        target = variables[fmu_of[connection.end_element]][connection.end_connector]
        if target.type != "Real":
            continue
        low, high = declared(source)
        low, high = sorted((connection.factor * low + connection.offset, connection.factor * high + connection.offset))
        target_low, target_high = declared(target)
        assert target_low <= low and high <= target_high, (
            f"{connection.start} in [{low}, {high}] feeds {connection.end} in [{target_low}, {target_high}]")
        checked += 1
    # balance: 15 kick -> plant, 8 kick -> controller, 38 plant -> torque model, 14 plant -> controller (FSRs,
    # IMU pitch, support-leg encoders), 2 torque model -> controller, 8 controller -> plant; push: + 2
    assert checked == {"SystemStructure.ssd": 23 + 38 + 2, "arm_passthrough.ssd": 23 + 38 + 2, "push.ssd": 23 + 38 + 4,
                       "balance.ssd": 15 + 8 + 38 + 14 + 2 + 8, "balance_push.ssd": 15 + 8 + 38 + 14 + 2 + 8 + 2}[ssd]
