"""Work on a Dask cluster: the same results as in process, faults, and bad addresses.

A real two-worker LocalCluster on the loopback interface is started once for the module.
"""

from __future__ import annotations

import json
import os
import pickle
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import flint
import pytest

import dynamics
from certify.abstraction.simulate import simulate
from certify.abstraction.transition_system import Abstraction
from certify.check import check_certificate
from certify.cli import main
from certify.cluster import DaskExecutor, InProcess, open_executor
from certify.errors import ClusterLostError, UsageError
from certify.format import certificate_json
from certify.pipeline import certify_network


def _without_created(text: str) -> str:
    cert = json.loads(text)
    cert.pop("created")
    return json.dumps(cert, sort_keys=True)


@pytest.fixture(scope="module")
def cluster() -> Iterator[Any]:
    from distributed import LocalCluster

    with LocalCluster(
        n_workers=2,
        threads_per_worker=1,
        processes=True,
        host="127.0.0.1",
        dashboard_address=None,
    ) as local:
        yield local


@pytest.fixture(scope="module")
def executor(cluster: Any) -> Iterator[DaskExecutor]:
    from distributed import Client

    client = Client(cluster, set_as_default=False)
    yield DaskExecutor(client, str(cluster.scheduler_address))
    client.close()


@pytest.fixture(scope="module")
def consensus_text() -> str:
    run = certify_network(dynamics.load_network("example:consensus"))
    return certificate_json(run.certificate)


def test_in_process_executor_keeps_order_and_counts() -> None:
    seen: list[int] = []
    out = InProcess().map(lambda s, t: s + t, 10, [1, 2, 3], [5, 6, 7], seen.append)
    assert out == [11, 12, 13]
    assert seen == [5, 6, 7]


def test_certificate_is_the_same_on_two_workers(
    executor: DaskExecutor, consensus_text: str
) -> None:
    run = certify_network(dynamics.load_network("example:consensus"), executor=executor)
    assert _without_created(certificate_json(run.certificate)) == _without_created(consensus_text)


def test_check_on_two_workers_reproduces_the_check(
    executor: DaskExecutor, consensus_text: str
) -> None:
    from certify.check_tasks import cover_prover

    here = check_certificate(json.loads(consensus_text))
    there = check_certificate(json.loads(consensus_text), cover_prover(executor))
    assert here.ok
    assert there.ok
    assert here.boxes == there.boxes
    # A wrong number is caught there too.
    bad = json.loads(consensus_text)
    bad["agents"][0]["L1"]["upper"] *= 0.9
    report = check_certificate(bad, cover_prover(executor))
    assert not report.ok
    assert any("L" in f.condition for f in report.failures)


def test_simulation_and_explicit_abstraction_are_the_same_on_two_workers(
    executor: DaskExecutor, consensus_text: str
) -> None:
    ab = Abstraction.from_certificate(json.loads(consensus_text))
    # Small batches, so that the transitions are split over several tasks.
    here = simulate(ab, 40, seed=3, batch=8)
    there = simulate(ab, 40, seed=3, batch=8, executor=executor)
    assert here.ok
    assert there.ok
    assert (here.worst_ratio, here.worst_at, here.max_target_error) == (
        there.worst_ratio,
        there.worst_at,
        there.max_target_error,
    )
    assert here.adversarial == there.adversarial
    assert ab.to_json(explicit=True, limit=10) == ab.to_json(
        explicit=True, limit=10, executor=executor
    )


def test_cover_outcomes_travel_as_upper_ends_of_phi() -> None:
    import copyreg

    from certify.check import CoverOutcome
    from certify.check_tasks import _ship, _unship

    # No process-wide rule turns every arb ball into one of its ends.
    assert flint.arb not in copyreg.dispatch_table
    third = flint.arb(1) / 3
    for x in (third, -flint.arb(2).sqrt(), flint.arb(0)):
        shipped = pickle.loads(pickle.dumps(_ship(CoverOutcome(7, x, None))))  # noqa: S301
        y = _unship(shipped).worst
        assert y is not None
        assert y.rad() == 0
        assert y >= x.upper()
        assert not y > x.upper() + flint.arb(2) ** -200
    for special in (flint.arb.nan(), flint.arb("inf")):
        y = _unship(_ship(CoverOutcome(1, special, None))).worst
        assert y is not None
        assert not y.is_finite()
    back = _unship(_ship(CoverOutcome(3, None, "the recorded cover is invalid")))
    assert (back.boxes, back.worst, back.problem) == (3, None, "the recorded cover is invalid")


def test_cli_scheduler_gives_the_same_file(cluster: Any, tmp_path: Path, capsys: Any) -> None:
    address = str(cluster.scheduler_address)
    assert main(["run", "example:consensus", "-o", str(tmp_path / "a"), "--format", "json"]) == 0
    argv = ["run", "example:consensus", "-o", str(tmp_path / "a"), "--format", "json"]
    first = (tmp_path / "a" / "certificate.json").read_text()
    assert main([*argv, "--scheduler", address]) == 0
    second = (tmp_path / "a" / "certificate.json").read_text()
    assert _without_created(first) == _without_created(second)
    err = capsys.readouterr().err
    assert f"Dask cluster at {address}, 2 worker(s)" in err
    # The check and the simulation run there as well.
    path = str(tmp_path / "a" / "certificate.json")
    assert main(["check", path, "--scheduler", address]) == 0
    assert main(["simulate", path, "--transitions", "20", "--scheduler", address]) == 0
    os.environ["CERTIFY_SCHEDULER"] = address
    try:
        assert main(["check", path]) == 0
        assert f"Dask cluster at {address}" in capsys.readouterr().err
    finally:
        del os.environ["CERTIFY_SCHEDULER"]


def test_a_worker_killed_mid_run_changes_nothing(cluster: Any, executor: DaskExecutor) -> None:
    network = dynamics.load_network("example:formation")
    reference = certificate_json(certify_network(network).certificate)
    client = executor.client
    killed: list[int] = []

    def kill_one_worker_once_busy() -> None:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            busy = [w for w, tasks in client.processing().items() if tasks]
            if busy:
                pid = client.run(os.getpid, workers=[busy[0]])[busy[0]]
                os.kill(pid, signal.SIGKILL)
                killed.append(pid)
                return
            time.sleep(0.05)

    killer = threading.Thread(target=kill_one_worker_once_busy)
    killer.start()
    run = certify_network(network, executor=executor)
    killer.join()
    assert killed, "no task was ever seen running"
    assert _without_created(certificate_json(run.certificate)) == _without_created(reference)
    client.wait_for_workers(2, timeout=60)  # the nanny restarts it for the other tests


def _start_scheduler() -> tuple[subprocess.Popen[bytes], subprocess.Popen[bytes], str]:
    port = 18000 + os.getpid() % 1000
    address = f"tcp://127.0.0.1:{port}"
    scheduler = subprocess.Popen(
        [sys.executable, "-m", "dask", "scheduler", "--host", "127.0.0.1", "--port", str(port),
         "--no-dashboard"],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )  # fmt: skip
    worker = subprocess.Popen(
        [sys.executable, "-m", "dask", "worker", address, "--nworkers", "1", "--nthreads", "1",
         "--no-dashboard"],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )  # fmt: skip
    return scheduler, worker, address


def test_cluster_gone_mid_run_exits_1_and_writes_nothing(tmp_path: Path, capsys: Any) -> None:
    from distributed import Client

    scheduler, worker, address = _start_scheduler()
    try:
        deadline = time.monotonic() + 60
        while True:  # wait until the worker has joined
            try:
                with Client(address, timeout=2) as probe:
                    if probe.scheduler_info()["workers"]:
                        break
            except OSError:
                pass
            assert time.monotonic() < deadline, "the scheduler did not start"
            time.sleep(0.5)

        def stop_scheduler_soon() -> None:
            time.sleep(4)
            scheduler.send_signal(signal.SIGKILL)

        stopper = threading.Thread(target=stop_scheduler_soon)
        stopper.start()
        out = tmp_path / "out"
        code = main(["run", "example:formation", "-o", str(out), "--scheduler", address])
        stopper.join()
        err = capsys.readouterr().err.strip().splitlines()
        assert code == 1
        assert err[-1].startswith(f"error: The Dask cluster at {address} went away")
        assert not out.exists()
    finally:
        for p in (scheduler, worker):
            p.kill()
            p.wait()


def test_unreachable_scheduler_exits_2_quickly(tmp_path: Path, capsys: Any) -> None:
    start = time.monotonic()
    out = tmp_path / "x"
    code = main(["run", "example:consensus", "--scheduler", "tcp://127.0.0.1:9", "-o", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert len(err) == 1
    assert err[0].startswith("error: --scheduler tcp://127.0.0.1:9: no Dask scheduler answered")
    assert time.monotonic() - start < 10
    assert not (out / "certificate.json").exists()


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["--scheduler", "nonsense"], "not a scheduler address"),
        (["--workers", "2", "--scheduler", "tcp://127.0.0.1:9"], "not both"),
        (["--workers", "0"], "--workers"),
    ],
)
def test_bad_cluster_options_exit_2(argv: list[str], needle: str, capsys: Any) -> None:
    code = main(["bounds", "example:consensus", *argv])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert len(err) == 1
    assert err[0].startswith("error:")
    assert needle in err[0]


def test_open_executor_refuses_a_zero_worker_count() -> None:
    with pytest.raises(UsageError, match="--workers"), open_executor(0):
        pass


def test_cluster_lost_is_a_runtime_error() -> None:
    assert issubclass(ClusterLostError, RuntimeError)


def test_one_worker_imports_no_dask(tmp_path: Path) -> None:
    code = (
        "import sys\n"
        "from certify.cli import main\n"
        f"assert main(['run', 'example:consensus', '-o', {str(tmp_path)!r}, '--format', 'json',"
        " '--workers', '1']) == 0\n"
        "assert not any(m == 'dask' or m.startswith(('dask.', 'distributed')) "
        "for m in sys.modules), 'dask was imported'\n"
    )
    env = {k: v for k, v in os.environ.items() if k != "CERTIFY_SCHEDULER"}
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    assert done.returncode == 0, done.stderr[-2000:]


def test_workers_flag_starts_a_local_cluster(tmp_path: Path, capsys: Any) -> None:
    argv = ["run", "example:consensus", "-o", str(tmp_path), "--format", "json"]
    assert main(argv) == 0
    first = (tmp_path / "certificate.json").read_text()
    assert main([*argv, "--workers", "2"]) == 0
    err = capsys.readouterr().err
    assert "Dask cluster started on this machine, 2 worker(s)" in err
    assert _without_created((tmp_path / "certificate.json").read_text()) == _without_created(first)


def test_workers_without_the_cluster_extra_name_the_extra(tmp_path: Path) -> None:
    # Dask made unimportable, as on a core install without the cluster extra.
    code = (
        "import sys\n"
        "sys.modules['distributed'] = None\n"
        "from certify.cli import main_exit\n"
        f"sys.argv = ['certify', 'run', 'example:consensus', '-o', {str(tmp_path / 'out')!r}, "
        "'--workers', '2']\n"
        "main_exit()\n"
    )
    env = {k: v for k, v in os.environ.items() if k != "CERTIFY_SCHEDULER"}
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    assert done.returncode == 2, done.stderr[-2000:]
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1, done.stderr
    assert "Traceback" not in done.stderr
    assert "--workers 2" in lines[0]
    assert "certify[cluster]" in lines[0]
    assert not (tmp_path / "out").exists()
