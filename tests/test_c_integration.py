"""Using the C controller from a C project: the header of `quadpath codegen-gains`, the build
lists' flags under -Wall -Wextra -Werror, and the host example of embedded/examples."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from quadpath.cli import main
from quadpath.control.c_config import config_of, observer_tables
from quadpath.scenario import build_path, load_scenario
from quadpath.scenario.build import build_controller, build_vehicles

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "scenarios"


def _literals(text: str) -> list[float]:
    return [float(v) for v in re.findall(r"QP_R\(([^)]+)\)", text)]


def test_codegen_gains_writes_the_scenario_controllers_numbers(tmp_path, capsys):
    assert main(["codegen-gains", str(SCENARIOS / "circle.toml"), "--out", str(tmp_path)]) == 0
    text = (tmp_path / "qp_config.h").read_text()
    scenario = load_scenario(SCENARIOS / "circle.toml")
    controller = build_controller(scenario, build_path(scenario.path, scenario.source), build_vehicles(scenario)[0])
    tables = observer_tables(controller.gains, controller.dt)
    observer = text[text.index("qp_observer qp_config_observer"):]
    names = ("Ad", "By0", "By1", "Bu", "tz", "Phi_s", "Gam_s")  # R16: the along-path LQG's model
    want = np.concatenate([np.ravel(tables[n]) for n in names])
    assert _literals(observer) == want.tolist()  # repr literals: exact in double
    gains = text[text.index("qp_gains qp_config_gains"):text.index("qp_observer qp_config_observer")]
    g = controller.gains
    assert g.lqg  # the Crazyflie's circle: the along-path LQG
    assert _literals(gains) == [*g.gamma, g.k, *g.a, *g.N, controller.speed, *g.kf_s, *g.kc_s, g.nu_s]
    assert ".lqg = 1," in gains
    assert config_of(controller)["qp_params"]["dt"] == pytest.approx(1.0 / scenario.controller.rate)
    assert "wrote" in capsys.readouterr().out


def test_codegen_gains_needs_the_observer_based_controller(tmp_path, capsys):
    assert main(["codegen-gains", str(SCENARIOS / "figure-eight-state.toml"), "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "controller" in err and "observer" in err and len(err.strip().splitlines()) == 1


@pytest.mark.skipif(shutil.which("make") is None or shutil.which(os.environ.get("CC", "cc")) is None,
                    reason="make or a C compiler is missing")
def test_host_example_builds_strictly_and_flies(tmp_path):
    """embedded/examples: codegen-curve + codegen-gains, the host list of sources.mk under
    -Wall -Wextra -Werror -pedantic (the model's waiver comes from sources.mk), init, step, status."""
    proc = subprocess.run(["make", "-C", str(ROOT / "embedded" / "examples"), "run", f"PYTHON={sys.executable}",
                           f"BUILD={tmp_path}"], capture_output=True, text=True, check=False)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    statuses = re.findall(r"status (\d)", proc.stdout)
    assert statuses == ["0"] * 5
