"""sabb_element.fmu and sabb.fmu inside systems, in real masters: fmpy, fmutool,
libcosim (from code, from an OSP file and from an SSP file) and fmucontainer."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.validation import validate_fmu

ROOT = Path(__file__).resolve().parents[2]
SYSTEM = ROOT / "examples" / "flexible_rotor"
LOAD = {"load_x": 0.0, "load_y": 2000.0, "load_z": 40.0}


def test_fmpy_and_fmutool_find_no_problem_in_the_element(element_fmu_path):
    assert validate_fmu(element_fmu_path) == []
    fmutool = Path(sys.executable).with_name("fmutool")
    r = subprocess.run([str(fmutool), "-input", element_fmu_path, "-check"], capture_output=True, text=True, timeout=300)
    text = r.stdout + r.stderr
    assert r.returncode == 0, text
    assert "compliant with FMI-2.0" in text and "No semantic error" in text, text
    md = read_model_description(element_fmu_path)
    assert md.coSimulation.providesDirectionalDerivative


def test_libcosim_runs_the_element_and_agrees_with_fmpy(element_fmu_path):
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimSlave import CosimLocalSlave

    log_output_level(CosimLogLevel.WARNING)
    inputs = {"delta_x": 1e-6, "delta_y": 17e-6, "delta_z": 3e-6, "v_y": 1e-3, "omega_s": 50.0}
    outputs = ["Fb_x", "Fb_y", "Fb_z", "Ft_y", "kt_yy", "theta_s", "Q_max"]
    execution = CosimExecution.from_step_size(step_size=int(1e6))
    index = execution.add_local_slave(local_slave=CosimLocalSlave(fmu_path=element_fmu_path, instance_name="bearing"))
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer=observer)
    vr = {v.name.decode(): v.reference for v in execution.slave_variables(index)}
    for name, value in inputs.items():
        assert execution.real_initial_value(index, vr[name], value)
    assert execution.simulate_until(target_time=int(0.1e9))
    cosim = np.array(observer.last_real_values(index, [vr[n] for n in outputs]))
    r = simulate_fmu(element_fmu_path, stop_time=0.1, output_interval=1e-3, start_values=inputs, output=outputs)
    fmpy = np.array([r[n][-1] for n in outputs])
    assert np.all(np.isfinite(cosim))
    assert np.allclose(cosim, fmpy, rtol=1e-12, atol=0), (cosim, fmpy)
    assert abs(fmpy[outputs.index("theta_s")] - 5.0) < 1e-12


def equilibrium(fmu_path, load):
    """sabb.fmu's own static equilibrium under `load`: δ right after initialization."""
    r = simulate_fmu(fmu_path, stop_time=1e-3, output_interval=1e-3,
                     start_values={f"F_{a}": load[f"load_{a}"] for a in "xyz"}, output=["delta_x", "delta_y", "delta_z"])
    return np.array([r["delta_x"][0], r["delta_y"][0], r["delta_z"][0]])


def test_in_fmucontainer_the_bearing_starts_at_the_equilibrium_of_the_load_it_receives(fmu_path, partners, tmp_path):
    """The load partner's output is 0 until its initialization ends; fmucontainer breaks
    the loop load -> bearing -> load and delivers the load only then."""
    for f in (fmu_path, partners["load"]):
        (tmp_path / Path(f).name).write_bytes(Path(f).read_bytes())
    (tmp_path / "loop.csv").write_text(
        "rule;from_fmu;from_port;to_fmu;to_port\n"
        "FMU;load.fmu;;;\nFMU;sabb.fmu;;;\n"
        + "".join(f"LINK;load.fmu;F_{a};sabb.fmu;F_{a}\n" for a in "xyz")
        + "LINK;sabb.fmu;delta_y;load.fmu;delta_y\n"
        + "".join(f"OUTPUT;sabb.fmu;delta_{a};;delta_{a}\n" for a in "xyz")
    )
    fmucontainer = Path(sys.executable).with_name("fmucontainer")
    r = subprocess.run([str(fmucontainer), "-container", "loop.csv:0.001", "-fmu-directory", str(tmp_path)],
                       capture_output=True, text=True, timeout=300, cwd=tmp_path)
    container = tmp_path / "loop.fmu"
    assert container.exists(), r.stdout + r.stderr
    out = simulate_fmu(str(container), stop_time=0.005, output_interval=1e-3, output=["delta_x", "delta_y", "delta_z"])
    expected = equilibrium(fmu_path, LOAD)
    first = np.array([out["delta_x"][1], out["delta_y"][1], out["delta_z"][1]])
    print("fmucontainer: first outputs", first, "equilibrium", expected,
          "relative", np.linalg.norm(first - expected) / np.linalg.norm(expected))
    assert np.linalg.norm(first - expected) <= 1e-6 * np.linalg.norm(expected)
    # At rest under a constant load it stays there.
    last = np.array([out["delta_x"][-1], out["delta_y"][-1], out["delta_z"][-1]])
    assert np.linalg.norm(last - expected) <= 1e-6 * np.linalg.norm(expected)


def test_in_libcosim_the_bearing_starts_at_the_equilibrium_of_the_load_it_receives(fmu_path, partners):
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimSlave import CosimLocalSlave

    log_output_level(CosimLogLevel.WARNING)
    execution = CosimExecution.from_step_size(step_size=int(1e6))
    load = execution.add_local_slave(local_slave=CosimLocalSlave(fmu_path=partners["load"], instance_name="load"))
    bearing = execution.add_local_slave(local_slave=CosimLocalSlave(fmu_path=fmu_path, instance_name="bearing"))
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer=observer)
    lv = {v.name.decode(): v.reference for v in execution.slave_variables(load)}
    bv = {v.name.decode(): v.reference for v in execution.slave_variables(bearing)}
    for a in "xyz":
        # libcosim's C status: 0 is success.
        assert execution.connect_real_variables(load, lv[f"F_{a}"], bearing, bv[f"F_{a}"]) == 0
    assert execution.connect_real_variables(bearing, bv["delta_y"], load, lv["delta_y"]) == 0
    names = ["delta_x", "delta_y", "delta_z"]
    assert execution.step()
    first = np.array(observer.last_real_values(bearing, [bv[n] for n in names]))
    expected = equilibrium(fmu_path, LOAD)
    print("libcosim: first outputs", first, "equilibrium", expected,
          "relative", np.linalg.norm(first - expected) / np.linalg.norm(expected))
    assert np.linalg.norm(first - expected) <= 1e-6 * np.linalg.norm(expected)


@pytest.mark.parametrize("structure", ["OspSystemStructure.xml", "ssp"])
def test_the_flexible_rotor_on_two_bearings_runs_in_libcosim(partners, element_fmu_path, structure):
    from sabb_studies.system import run_system

    observe = [("rotor", n) for n in ("delta_A_x", "delta_A_y", "delta_B_x", "delta_B_y", "disk_y")]
    observe += [("bearing_A", "Ft_y"), ("bearing_B", "Ft_y"), ("drivetrain", "omega_s")]
    r = run_system(SYSTEM / structure, stop=0.1, observe=observe, step=1e-4)
    assert all(np.all(np.isfinite(v)) for v in r.values())
    # The journals carry the disk load and the rotor's weight between them, symmetrically.
    shaft_mass = 7850.0 * np.pi * 0.03**2 / 4 * 0.6
    weight = 2000.0 + (5.0 + shaft_mass) * 9.81
    total = r["bearing_A.Ft_y"][-200:].mean() + r["bearing_B.Ft_y"][-200:].mean()
    assert abs(total - weight) <= 1e-3 * weight, (total, weight)
    assert abs(r["rotor.delta_A_y"][-1] - r["rotor.delta_B_y"][-1]) <= 1e-3 * r["rotor.delta_A_y"][-1]
    # ... at the deflection that carries half of it (the element's own static equilibrium),
    # and the drivetrain spins them up.
    h = simulate_fmu(element_fmu_path, stop_time=1e-3, output_interval=1e-3, start_values={"F_static_y": weight / 2},
                     output=["delta_static_y"])
    half = h["delta_static_y"][0]
    assert abs(r["rotor.delta_A_y"][-200:].mean() - half) <= 2e-3 * half
    assert r["drivetrain.omega_s"][-1] > 50.0


@pytest.mark.parametrize("sigma", [0.0025, 2.5e-5])
def test_the_fmpy_master_with_a_rigid_rotor_reproduces_sabb(partners, sigma):
    """examples/rigid_rotor/run_fmpy.py: Gauss-Seidel with the element's Jacobian, 1e-5 s,
    against the monolithic sabb.fmu (the Rust coupling table gives 1.9e-3..4.1e-3 here)."""
    sys.path.insert(0, str(ROOT / "examples" / "rigid_rotor"))
    from run_fmpy import main

    error = main(h=1e-5, sigma=sigma, duration=0.02, rotor_fmu=partners["rigid_rotor"])
    assert np.all(error <= 1e-2), error


def test_the_import_graph_in_docs_is_current_and_has_no_cycle():
    r = subprocess.run([sys.executable, str(ROOT / "scripts" / "import_graph.py"), "--check"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr


def test_the_flexible_rotor_runs_in_one_command(tmp_path, partners):
    r = subprocess.run([sys.executable, str(SYSTEM / "run_libcosim.py"), str(tmp_path)], capture_output=True, text=True,
                       timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    assert (tmp_path / "flexible_rotor_orbits.png").stat().st_size > 10_000
    data = np.loadtxt(tmp_path / "flexible_rotor.csv", delimiter=",", skiprows=1)
    assert data.shape == (6000, 7) and np.all(np.isfinite(data))


def test_the_rigid_rotor_example_runs_in_one_command(partners):
    """The README's command for examples/rigid_rotor/run_fmpy.py, as a user types it."""
    r = subprocess.run([sys.executable, str(ROOT / "examples" / "rigid_rotor" / "run_fmpy.py"), "1e-5", "0.0025"],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    errors = [float(x) for x in r.stdout.strip().splitlines()[-1].split("=")[-1].split("/")]
    assert len(errors) == 3 and all(0 < e <= 1e-2 for e in errors), r.stdout
