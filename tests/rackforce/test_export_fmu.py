"""The FMI 2.0 co-simulation FMU of the LT/BT estimators: fmpy's validation, and a simulation through
fmpy's FMI calls equal to the Python estimator on the same inputs to 1e-9."""

import shutil

import numpy as np
import pytest

from sharedsteer.errors import InputError

fmpy = pytest.importorskip("fmpy", reason="fmpy is the FMU test oracle: pip install fmpy")
if shutil.which("cc") is None:
    pytest.skip("no C compiler (cc); install gcc", allow_module_level=True)

from fmpy import extract, read_model_description  # noqa: E402
from fmpy.fmi2 import FMU2Slave  # noqa: E402
from fmpy.validation import validate_fmu  # noqa: E402

from sharedsteer.rackforce import estimate  # noqa: E402
from sharedsteer.rackforce.export_fmu import OUTPUTS, build_fmu  # noqa: E402


def _simulate(path, t, cols):
    """Set the inputs at each communication point, read the outputs, step: the FMI 2.0 master loop."""
    md = read_model_description(str(path))
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(path)),
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName="test")
    fmu.instantiate()
    fmu.setupExperiment(startTime=float(t[0]))
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    vr = {v.name: v.valueReference for v in md.modelVariables}
    ins = [vr[n] for n in ("steering_angle", "speed", "lateral_slope", "longitudinal_slope")]
    outs = [vr[n] for n, _, _ in OUTPUTS]
    ys = []
    for k in range(t.size):
        fmu.setReal(ins, [float(c[k]) for c in cols])
        ys.append(fmu.getReal(outs))
        if k + 1 < t.size:
            fmu.doStep(currentCommunicationPoint=float(t[k]), communicationStepSize=float(t[k + 1] - t[k]))
    fmu.terminate()
    fmu.freeInstance()
    return np.array(ys)


@pytest.mark.parametrize("estimator,model", [("lt", "linear"), ("bt", "brush")])
def test_fmu_validates_and_equals_the_python_estimator(tmp_path, estimator, model):
    path = build_fmu(estimator, tmp_path / f"rf_{estimator}.fmu")
    assert validate_fmu(str(path)) == []
    rng = np.random.default_rng(4)
    # variable communication steps (2-6 ms), a slalom at 30 km/h with a stop-and-go speed, slopes
    t = np.concatenate([[0.0], np.cumsum(rng.uniform(0.002, 0.006, 1499))])
    delta = (30 / 16) * np.pi / 180 * np.sin(2 * np.pi * 0.5 * t)
    u = np.clip(8.3 * np.sin(0.8 * t) + 4.0, 0.0, None)  # through standstill (below min_speed)
    theta, phi = 0.05 * np.sin(2 * np.pi * 0.05 * t), 0.02 * np.cos(t)
    ys = _simulate(path, t, (delta, u, theta, phi))
    ref = estimate(model, {"time": t, "steering_angle": delta, "speed": u, "lateral_slope": theta,
                           "longitudinal_slope": phi})
    for j, (name, _, _) in enumerate(OUTPUTS):
        err = np.max(np.abs(ys[:, j] - ref[name])) / np.ptp(ref[name])
        assert err <= 1e-9, f"{name}: {err:.3g} of its range"
    assert np.ptp(ref["rack_force"]) > 100.0


def test_fmu_contents_and_errors(tmp_path):
    import zipfile

    path = build_fmu("bt", tmp_path / "bt.fmu", vehicle="d_class_sedan")
    names = zipfile.ZipFile(path).namelist()
    assert set(names) == {"modelDescription.xml", "sources/sharedsteer_rackforce_bt.c",
                          "binaries/linux64/sharedsteer_rackforce_bt.so"}
    src = zipfile.ZipFile(path).read("sources/sharedsteer_rackforce_bt.c").decode()
    assert "Python" not in src and "#include <Python.h>" not in src and "fmi2DoStep" in src
    md = read_model_description(str(path))
    assert [v.name for v in md.modelVariables if v.causality == "input"] == [
        "steering_angle", "speed", "lateral_slope", "longitudinal_slope"]
    assert {v.name: v.unit for v in md.modelVariables}["rack_force"] == "N"
    # a wrong GUID is refused by fmi2Instantiate
    fmu = FMU2Slave(guid="{00000000-0000-0000-0000-000000000000}", unzipDirectory=extract(str(path)),
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName="bad")
    with pytest.raises(Exception):
        fmu.instantiate()
    with pytest.raises(InputError, match="rigid ring estimator has no C export"):
        build_fmu("rr", tmp_path / "rr.fmu")
    with pytest.raises(InputError, match="ends in .fmu"):
        build_fmu("bt", tmp_path / "bt.zip")
    with pytest.raises(InputError, match="C compiler 'no-such-cc' not found"):
        build_fmu("bt", tmp_path / "x.fmu", compiler="no-such-cc")


def test_cli_export_fmu(tmp_path, capsys):
    import json

    from sharedsteer.cli.main import main

    assert main(["export", "fmu", "--model", "rackforce", "--estimator", "lt", "--out", str(tmp_path / "lt.fmu"),
                 "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["model_identifier"] == "sharedsteer_rackforce_lt" and validate_fmu(d["fmu"]) == []
    assert main(["export", "fmu", "--model", "steering", "--out", str(tmp_path / "s.fmu")]) == 2
    assert "not implemented yet" in capsys.readouterr().err
