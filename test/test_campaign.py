"""``aeroelastic-ros campaign``: bad specs refused in one line, the same table bit for bit from one
process, a process pool and a real Dask LocalCluster, reruns that skip finished cases, a case that
raises recorded, and a real SIGINT leaving a partial table that the next run completes."""

import csv
import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from aeroelastic_ros.campaign import cases as cases_mod
from aeroelastic_ros.campaign import spec as spec_mod
from aeroelastic_ros.campaign.runners import run_case, tuned_gust
from aeroelastic_ros.cli import main

ROOT = Path(__file__).resolve().parent.parent
GOLAND = ROOT / "config" / "goland.yaml"
DEFAULT = ROOT / "config" / "default.yaml"

LOADS = f"""
campaign: t-loads
config: {GOLAND}
compute: loads
settings: {{duration_s: 1.0, h: 0.1}}
pulse: {{kind: tuned_gust, U_ref_m_s: 17.07, F_g: 1.0}}
cases:
  product:
    speed_m_s: [90.0, 110.0]
    pulse.H_m: {{from: 9.0, to: 107.0, n: 3}}
  list:
    - {{}}
    - {{inertia_per_length: 0.5}}
"""

FLIGHTS = f"""
campaign: t-flights
config: {DEFAULT}
compute: flight
settings: {{duration_s: 3.0, monitor: true}}
pulse: {{kind: blast, amplitude: 0.02, tau_p: 15.0, t_start_s: [0.5]}}
cases:
  product:
    monitor.sweep_bootstrap: [10]
  monte_carlo:
    n: 3
    seed: 7
    scatter:
      speed_m_s: {{uniform: [70.0, 110.0]}}
"""


def _spec(tmp_path, text, name="c.yaml"):
    p = tmp_path / name
    p.write_text(text)
    return str(p)


def _run(spec, out, *extra):
    return main(["campaign", spec, "--out", str(out), "--no-plots", "--quiet", *extra])


@pytest.mark.parametrize(
    "edit, key",
    [
        (("compute: loads", "compute: lods"), "'compute'"),
        (("speed_m_s: [90.0, 110.0]", "speed_m_z: [90.0]"), "'cases.product.speed_m_z'"),
        (("speed_m_s: [90.0, 110.0]", "speed_m_s: [-1.0]"), "'cases.product.speed_m_s'"),
        (("pulse.H_m: {from: 9.0, to: 107.0, n: 3}", "pulse.H_m: [5.0]"),
         "'cases.product.pulse.H_m'"),
        (("F_g: 1.0", "F_g: 1.5"), "'pulse.F_g'"),
        (("h: 0.1", "h: 0.1, what: 1"), "'settings.what'"),
        (("- {inertia_per_length: 0.5}", "- {simulator.dt: 7}"), "'cases.list[1].simulator.dt'"),
    ],
)  # fmt: skip
def test_a_bad_spec_is_one_line_naming_the_key_exit_2(tmp_path, capsys, edit, key):
    spec = _spec(tmp_path, LOADS.replace(*edit))
    assert _run(spec, tmp_path / "out") == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and key in err, err
    assert not (tmp_path / "out").exists()  # nothing written


def test_the_tuned_gust_law_of_cs25_341():
    from aeroelastic_ros.model.config import load_wing

    wing = load_wing(str(GOLAND))
    U_ds, w0, tau_p = tuned_gust(wing, 107.0, 17.07, 1.0)
    assert U_ds == 17.07 and math.isclose(w0, 17.07 / 120.0)
    assert math.isclose(tuned_gust(wing, 9.0, 17.07, 0.5)[0], 17.07 * 0.5 * (9 / 107) ** (1 / 6))
    assert math.isclose(tau_p, 2 * 107.0 / wing.b)  # no sweep: τ_p = 2H/b


def test_seed_and_hash_come_from_the_case_not_its_place(tmp_path):
    c = spec_mod.load(_spec(tmp_path, LOADS))
    a = list(cases_mod.expand(c))
    assert len(a) == cases_mod.count(c) == 12 and len({k.hash for k in a}) == 12
    rev = spec_mod.load(_spec(tmp_path, LOADS.replace("[90.0, 110.0]", "[110.0, 90.0]"), "r.yaml"))
    b = {k.hash: k.seed for k in cases_mod.expand(rev)}
    assert {k.hash: k.seed for k in a} == b  # reordered grid: the same cases, seeds and hashes


def test_a_case_result_is_what_a_direct_simulate_gives(tmp_path):
    """One case of the tuned-gust search against ``aeroelastic-ros simulate`` itself."""
    c = spec_mod.load(_spec(tmp_path, LOADS))
    k = next(cases_mod.expand(c))
    job = {"compute": c.compute, "settings": c.settings, "pulse": c.pulse, "base": c.base}
    r = run_case(job, k.params, k.hash)
    assert r["error"] == ""
    o = r["outputs"]
    csv_path = tmp_path / "sim.csv"
    tau_end = 1.0 * 90.0 / (1.8288 / 2)
    assert main(["simulate", str(GOLAND), "--pulse", "gust_1cos", "--amplitude", repr(o["w0"]),
                 "--tau-p", repr(o["tau_p"]), "--tau-end", repr(tau_end), "--h", "0.1",
                 "--csv", str(csv_path), "--set", "speed_m_s=90.0"]) == 0  # fmt: skip
    rows = list(csv.DictReader(csv_path.open()))
    N = [float(r["N"]) for r in rows]
    assert math.isclose(max(N), o["N_max"], rel_tol=1e-10)
    assert math.isclose(min(N), o["N_min"], rel_tol=1e-10)


def _table(out) -> bytes:
    return (Path(out) / "results.csv").read_bytes()


def test_serial_processes_and_dask_give_the_same_table_bit_for_bit(tmp_path):
    spec = _spec(tmp_path, LOADS)
    assert _run(spec, tmp_path / "serial", "--scheduler", "serial") == 1  # one wing raises
    assert _run(spec, tmp_path / "pool", "--scheduler", "processes", "--workers", "2") == 1
    assert _run(spec, tmp_path / "dask", "--scheduler", "dask-local", "--workers", "2") == 1
    t = _table(tmp_path / "serial")
    assert t == _table(tmp_path / "pool") == _table(tmp_path / "dask")
    rows = list(csv.DictReader(t.decode().splitlines()))
    assert len(rows) == 12 and "speed_m_s [m/s]" in rows[0] and "lift_max [N/m]" in rows[0]
    bad = [r for r in rows if r["error [-]"]]
    assert len(bad) == 6 and all("static_unbalance" in r["error [-]"] for r in bad)
    assert all(r["inertia_per_length [kg·m]"] == "0.5" for r in bad)
    good = [r for r in rows if not r["error [-]"]]
    assert all(float(r["dN_abs_max [-]"]) > 0 for r in good)
    s = json.loads((tmp_path / "dask" / "summary.json").read_text())
    assert s["errors"] == 6 and len(s["tuned_gust_search"]) == 2


def test_flights_with_the_monitor_are_bit_identical_on_a_pool_and_on_dask(tmp_path):
    spec = _spec(tmp_path, FLIGHTS)
    assert _run(spec, tmp_path / "pool", "--workers", "2") == 0
    assert _run(spec, tmp_path / "dask", "--scheduler", "dask-local", "--workers", "2") == 0
    assert _table(tmp_path / "pool") == _table(tmp_path / "dask")
    rows = list(csv.DictReader(_table(tmp_path / "pool").decode().splitlines()))
    assert len(rows) == 3 and all(int(r["identified_steps [-]"]) == 1 for r in rows)
    assert all(abs(float(r["zeta_error [-]"])) < 1e-4 for r in rows)


def test_a_rerun_skips_finished_cases_and_retries_on_request(tmp_path, capsys):
    spec = _spec(tmp_path, LOADS)
    out = tmp_path / "out"
    assert _run(spec, out, "--scheduler", "serial") == 1
    first = _table(out)
    journal = (out / "journal.jsonl").read_text().splitlines()
    assert len(journal) == 12
    (out / "journal.jsonl").write_text("\n".join(journal[:9]) + "\n" + journal[9][:30])  # torn
    assert main(["campaign", spec, "--out", str(out), "--no-plots", "--scheduler", "serial"]) == 1
    err = capsys.readouterr().err
    assert "9 done before, 3 to run" in err
    assert _table(out) == first
    n = len((out / "journal.jsonl").read_text().splitlines())
    assert _run(spec, out, "--scheduler", "serial", "--retry-errors") == 1
    assert len((out / "journal.jsonl").read_text().splitlines()) == n + 6  # the 6 errors again
    assert _table(out) == first


def test_sigint_leaves_a_consistent_partial_table_that_the_next_run_completes(tmp_path):
    spec = _spec(tmp_path, FLIGHTS.replace("n: 3", "n: 12"))
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "aeroelastic_ros.cli", "campaign", spec, "--out", str(out),
           "--no-plots", "--workers", "2"]  # fmt: skip
    p = subprocess.Popen(cmd, stderr=subprocess.PIPE, text=True)
    journal = out / "journal.jsonl"
    deadline = time.monotonic() + 240
    while time.monotonic() < deadline and p.poll() is None:
        if journal.exists() and len(journal.read_text().splitlines()) >= 2:
            break
        time.sleep(0.05)
    assert p.poll() is None, p.stderr.read()
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=120)
    assert p.returncode == 130, err
    assert "interrupted" in err
    part = list(csv.DictReader((out / "results.csv").open()))
    done = [json.loads(x) for x in journal.read_text().splitlines()]
    assert 2 <= len(part) < 12 and len(part) == len(done)
    assert all(r["error [-]"] == "" and r["zeta_error [-]"] != "" for r in part)
    assert [int(r["case [-]"]) for r in part] == sorted(int(r["case [-]"]) for r in part)
    assert not list(out.glob("*.tmp"))
    r = subprocess.run(cmd, stderr=subprocess.PIPE, text=True, timeout=400)
    assert r.returncode == 0, r.stderr
    assert f"{len(part)} done before, {12 - len(part)} to run" in r.stderr
    full = {row["case [-]"]: row for row in csv.DictReader((out / "results.csv").open())}
    assert len(full) == 12
    assert all(full[row["case [-]"]] == row for row in part)  # finished rows unchanged


def test_plots_are_written(tmp_path):
    spec = _spec(tmp_path, LOADS.replace("  list:\n    - {}\n    - {inertia_per_length: 0.5}\n",
                                         ""))  # fmt: skip
    out = tmp_path / "out"
    assert main(["campaign", spec, "--out", str(out), "--quiet", "--scheduler", "serial"]) == 0
    for f in ("worst_load_vs_H.png", "worst_lift_vs_H.png", "plots.rrd"):
        assert (out / f).stat().st_size > 1000, f
    assert (out / "worst_load_vs_H.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert os.path.exists(out / "summary.json")


def test_a_flight_case_bag_is_byte_for_byte_what_aeroelastic_ros_fly_writes(tmp_path):
    """``bags: true``: the case's bag against ``aeroelastic-ros fly --monitor`` of the same tuned
    gust, and the table's peak N against the bag read by the independent mcap-ros2 decoder."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    spec = _spec(
        tmp_path,
        f"""
campaign: t-fly
config: {DEFAULT}
compute: flight
bags: true
settings: {{duration_s: 3.0, monitor: true}}
pulse: {{kind: tuned_gust, U_ref_m_s: 17.07, F_g: 1.0, t_start_s: [1.0]}}
cases:
  product:
    pulse.H_m: [30.0]
""",
    )
    out = tmp_path / "out"
    assert _run(spec, out, "--scheduler", "serial") == 0
    row = next(csv.DictReader((out / "results.csv").open()))
    (tmp_path / "s.yaml").write_text(
        "pulse_injector:\n  ros__parameters:\n    schedule_kind: [gust_1cos]\n"
        f"    schedule_t_start: [1.0]\n    schedule_amplitude: [{row['w0 [-]']}]\n"
        f"    schedule_tau_p: [{row['tau_p [-]']}]\n    schedule_tau_w: [1.0]\n"
    )
    fly = tmp_path / "fly.mcap"
    assert main(["fly", str(DEFAULT), "--schedule", str(tmp_path / "s.yaml"), "--duration",
                 "3", "--bag", str(fly), "--monitor", "--id-prefix", "case-"]) == 0  # fmt: skip
    bag = out / "bags" / f"{row['hash [-]']}.mcap"
    assert bag.read_bytes() == fly.read_bytes()
    with bag.open("rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        N = [
            m.vector.z for _, _, _, m in reader.iter_decoded_messages(topics=["/wing/load_factor"])
        ]
    assert len(N) == int(row["samples [-]"]) and max(N) == float(row["N_max [-]"])


def test_a_running_dask_scheduler_by_its_tcp_address(tmp_path):
    """``--scheduler tcp://HOST:PORT``: a scheduler with two workers on loopback, started here as
    a cluster would be, and the table equal to the serial one."""
    from distributed import LocalCluster

    spec = _spec(tmp_path, LOADS)
    assert _run(spec, tmp_path / "serial", "--scheduler", "serial") == 1
    with LocalCluster(n_workers=2, threads_per_worker=1, host="127.0.0.1", scheduler_port=0,
                      dashboard_address=None) as cluster:  # fmt: skip
        addr = cluster.scheduler_address
        assert addr.startswith("tcp://127.0.0.1:")
        assert _run(spec, tmp_path / "tcp", "--scheduler", addr) == 1
    assert _table(tmp_path / "tcp") == _table(tmp_path / "serial")
    s = json.loads((tmp_path / "tcp" / "summary.json").read_text())
    assert s["run"]["executor"] == f"Dask cluster {addr} (2 threads)"


def test_an_unreachable_scheduler_is_one_line_exit_2(tmp_path, capsys):
    spec = _spec(tmp_path, LOADS)
    assert _run(spec, tmp_path / "o", "--scheduler", "tcp:/nowhere") == 2
    assert "--scheduler" in capsys.readouterr().err
