"""Sweeps under hostile input, faults and concurrency: another plan on --resume, a merge cut short, bad
schedulers, too many jobs, SIGTERM, and an output folder that cannot be used."""

from __future__ import annotations

import errno
import os
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pyarrow.parquet as pq
import pytest
from typer.testing import CliRunner

from maresim.campaign.sweep import PARTS_FOLDER, PLAN_FILE, RUNS_FILE, SweepPlan, run_sweep
from maresim.cli import app
from maresim.errors import InputError
from maresim.missions import PAPER_MISSIONS

STATION = PAPER_MISSIONS / "station.toml"
SHORT = Path(__file__).parent / "data" / "sweep_short_station.toml"
#: A bound on every wait of these tests (never asserted: it only keeps a hang from lasting forever).
PATIENCE = 120.0


def _sweep(*arguments: str):
    return CliRunner().invoke(app, ["sweep", *arguments])


def _snapshot(folder: Path) -> dict[str, bytes]:
    return {str(path.relative_to(folder)): path.read_bytes() for path in sorted(folder.rglob("*")) if path.is_file()}


@pytest.fixture(scope="module")
def short_sweep(tmp_path_factory):
    """A whole sweep of the short mission with a dispersion: (its folder, its table, the dispersion file)."""
    folder = tmp_path_factory.mktemp("short")
    dispersion = folder / "current.dispersion.toml"
    dispersion.write_text('[parameters]\n"current.speed" = { distribution = "uniform", low = 0.0, high = 0.4 }\n')
    out = folder / "out"
    run_sweep(SweepPlan(mission_path=SHORT, runs=6, seed=3, dispersion_path=dispersion), out, jobs=2)
    return out, pq.read_table(out / RUNS_FILE), dispersion


def test_a_sweep_without_plots_writes_every_other_file_the_same(short_sweep, tmp_path):
    """`maresim sweep --no-plots` of short_sweep's plan: the folder short_sweep wrote (with its plots) less its
    plots, every file byte for byte (runs.parquet, sweep.json, the plan, the paths, the mission as flown).
    Planted bug seen failing: the flag not passed on to run_sweep (the plots written)."""
    from maresim.campaign.summary import SWEEP_FIGURES

    out, _, dispersion = short_sweep
    result = _sweep(str(SHORT), "--runs", "6", "--seed", "3", "--disperse", str(dispersion), "--jobs", "1",
                    "--no-plots", "--out", str(tmp_path / "bare"))
    assert result.exit_code == 0, result.output

    def files(folder: Path) -> list[str]:
        return sorted(p.relative_to(folder).as_posix() for p in folder.rglob("*") if p.is_file()
                      and not p.name.startswith("."))

    drawn = [name for name in files(out) if name in SWEEP_FIGURES]
    kept = [name for name in files(out) if name not in SWEEP_FIGURES]
    assert sorted(drawn) == sorted(SWEEP_FIGURES) and {"runs.parquet", "sweep.json"} <= set(kept)
    assert files(tmp_path / "bare") == kept
    for name in kept:
        assert (tmp_path / "bare" / name).read_bytes() == (out / name).read_bytes(), name


# --- --resume of another plan ----------------------------------------------------------------------


def test_resume_with_another_seed_or_runs_is_refused_naming_the_difference(short_sweep, tmp_path):
    """--resume used to merge runs of another plan into one table and exit 0."""
    out, _, dispersion = short_sweep
    before = _snapshot(out)
    result = _sweep(str(SHORT), "--runs", "6", "--seed", "4", "--disperse", str(dispersion), "--out", str(out),
                    "--resume")
    assert result.exit_code == 2, result.output
    assert result.output.strip() == f"maresim: {out}: --resume of another plan: seed: this sweep was started with 3, --seed is 4"
    result = _sweep(str(SHORT), "--runs", "9", "--seed", "4", "--disperse", str(dispersion), "--out", str(out),
                    "--resume")
    assert result.exit_code == 2
    assert "  - seed: this sweep was started with 3, --seed is 4\n" in result.output
    assert "  - runs: this sweep was started with 6, --runs is 9\n" in result.output
    assert _snapshot(out) == before  # nothing flown, nothing rewritten


def test_resume_with_other_mission_or_dispersion_bytes_is_refused(short_sweep, tmp_path):
    """The files are compared by their SHA-256: an edited mission, another dispersion, or none at all."""
    out, _, dispersion = short_sweep
    before = _snapshot(out)
    edited = tmp_path / "edited.toml"
    edited.write_text(SHORT.read_text() + "# one comment more\n")
    result = _sweep(str(edited), "--runs", "6", "--seed", "3", "--disperse", str(dispersion), "--out", str(out),
                    "--resume")
    assert result.exit_code == 2
    assert f"mission: this sweep was started with {SHORT.resolve()} (SHA-256 " in result.output
    assert f"the mission file is {edited.resolve()} (SHA-256 " in result.output
    other = tmp_path / "other.dispersion.toml"
    other.write_text(dispersion.read_text().replace("high = 0.4", "high = 0.3"))
    result = _sweep(str(SHORT), "--runs", "6", "--seed", "3", "--disperse", str(other), "--out", str(out), "--resume")
    assert result.exit_code == 2 and f"--disperse is {other.resolve()}" in result.output
    result = _sweep(str(SHORT), "--runs", "6", "--seed", "3", "--out", str(out), "--resume")
    assert result.exit_code == 2
    assert f"dispersion: this sweep was started with {dispersion.resolve()}, --disperse is not given" in result.output
    assert _snapshot(out) == before


def test_resume_of_the_same_plan_from_a_copied_file_is_accepted(short_sweep, tmp_path):
    """Same bytes under another path are the same plan: the resume completes and changes no row."""
    out, table, dispersion = short_sweep
    copy = tmp_path / "copy"
    shutil.copytree(out, copy)
    mission = tmp_path / "moved.toml"
    mission.write_bytes(SHORT.read_bytes())
    result = _sweep(str(mission), "--runs", "6", "--seed", "3", "--disperse", str(dispersion), "--out", str(copy),
                    "--resume", "--jobs", "1", "--no-plots")
    assert result.exit_code == 0, result.output
    assert "(0 flown now" in result.output
    assert pq.read_table(copy / RUNS_FILE).equals(table)


def test_a_folder_with_runs_but_no_plan_record_is_not_resumed(short_sweep, tmp_path):
    out, _, dispersion = short_sweep
    copy = tmp_path / "copy"
    shutil.copytree(out, copy)
    (copy / PLAN_FILE).unlink()
    with pytest.raises(InputError, match=f"holds {RUNS_FILE} but no {PLAN_FILE}"):
        run_sweep(SweepPlan(mission_path=SHORT, runs=6, seed=3, dispersion_path=dispersion), copy, resume=True)


# --- a merge cut short -----------------------------------------------------------------------------


def test_a_merge_killed_before_removing_its_parts_resumes(short_sweep, tmp_path):
    """The state a SIGKILL leaves right after the merge replaced runs.parquet but before it removed its
    parts: every later --resume failed with 'hold some runs twice'. Built on disk exactly: the parts as
    they were when the last one was written, put back beside the merged runs.parquet."""
    _, table, dispersion = short_sweep
    plan = SweepPlan(mission_path=SHORT, runs=6, seed=3, dispersion_path=dispersion)
    out, kept = tmp_path / "out", tmp_path / "kept"

    def keep_the_parts(done, total):
        if done == total:
            shutil.copytree(out / PARTS_FOLDER, kept)

    run_sweep(plan, out, jobs=2, progress=keep_the_parts, plots=False)
    assert not (out / PARTS_FOLDER).exists() and len(list(kept.glob("part-*.parquet"))) >= 2
    shutil.copytree(kept, out / PARTS_FOLDER)
    (out / "sweep.json").unlink()  # the merge was killed before the summary
    outcome = run_sweep(plan, out, jobs=1, resume=True, plots=False)
    assert outcome.computed == 0
    assert pq.read_table(out / RUNS_FILE).equals(table)
    assert not (out / PARTS_FOLDER).exists() and (out / "sweep.json").exists()
    assert sorted(path.name for path in (out / "paths").iterdir()) == [f"path-{k:07d}.npy" for k in range(6)]


# --- schedulers ------------------------------------------------------------------------------------


@pytest.mark.parametrize("address", ["garbage", "http://127.0.0.1:8786", "tcp://127.0.0.1", "tcp://127.0.0.1:0",
                                     "tcp://127.0.0.1:70000", "tcp://:8786", "tcp://127.0.0.1:8786/path",
                                     "tls://127.0.0.1:8786"])
def test_a_scheduler_address_of_another_form_is_one_line_and_exit_2(tmp_path, address):
    """These gave tracebacks from Dask; none may touch the output folder."""
    result = _sweep(str(SHORT), "--runs", "2", "--scheduler", address, "--out", str(tmp_path / "out"))
    assert result.exit_code == 2, result.output
    assert result.output.strip() == (f"maresim: scheduler = {address!r}: must be 'local' or tcp://HOST:PORT with "
                                     f"PORT in [1, 65535], for example tcp://10.0.0.5:8786")
    assert not (tmp_path / "out").exists()


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


class _Server:
    """A TCP server on 127.0.0.1 that accepts and then sends ``reply`` (b'': says nothing), until closed."""

    def __init__(self, reply: bytes) -> None:
        self.reply = reply
        self.listener = socket.create_server(("127.0.0.1", 0))
        self.port = self.listener.getsockname()[1]
        self.connections: list[socket.socket] = []
        self.thread = threading.Thread(target=self._serve, daemon=True)
        self.thread.start()

    def _serve(self) -> None:
        while True:
            try:
                connection, _ = self.listener.accept()
            except OSError:
                return  # closed
            self.connections.append(connection)
            if self.reply:
                connection.sendall(self.reply)

    def close(self) -> None:
        self.listener.shutdown(socket.SHUT_RDWR)  # wakes the accept() of the serving thread (close alone does not)
        self.listener.close()
        for connection in self.connections:
            connection.close()
        self.thread.join(PATIENCE)


@pytest.fixture
def server(request):
    made = []

    def make(reply: bytes) -> _Server:
        made.append(_Server(reply))
        return made[-1]

    yield make
    for each in made:
        each.close()


def test_a_port_where_nothing_listens_is_one_line_and_exit_2(tmp_path):
    """An unreachable scheduler gave a traceback after 12 s."""
    address = f"tcp://127.0.0.1:{_free_port()}"
    result = _sweep(str(SHORT), "--runs", "2", "--scheduler", address, "--out", str(tmp_path / "out"))
    assert result.exit_code == 2, result.output
    assert result.output.strip() == f"maresim: scheduler = {address!r}: cannot be reached (Connection refused)"
    assert not (tmp_path / "out").exists()


def test_a_server_that_answers_garbage_is_not_taken_for_a_scheduler(tmp_path, server):
    """Dask read the garbage as the length of a 3 EiB frame and raised a MemoryError traceback."""
    garbage = server(b"HTTP/1.1 400 Bad Request\r\n\r\n" * 4)
    address = f"tcp://127.0.0.1:{garbage.port}"
    result = _sweep(str(SHORT), "--runs", "2", "--scheduler", address, "--out", str(tmp_path / "out"))
    assert result.exit_code == 2, result.output
    assert result.output.startswith(f"maresim: scheduler = {address!r}: something answers there, but not a Dask "
                                    f"scheduler (")
    assert len(result.output.strip().splitlines()) == 1
    assert not (tmp_path / "out").exists()


def test_a_server_that_says_nothing_is_refused_at_our_deadline(tmp_path, server):
    """A peer that accepts and stays silent made Client() wait forever; the deadline is ours (short here)."""
    address = f"tcp://127.0.0.1:{server(b'').port}"
    with pytest.raises(InputError, match=rf"scheduler = '{address}': no answer as a Dask scheduler within 0.5 s"):
        run_sweep(SweepPlan(mission_path=SHORT, runs=2, seed=1), tmp_path / "out", scheduler=address,
                  handshake_timeout=0.5)
    assert not (tmp_path / "out").exists()
    # the attempt was cancelled at the deadline, not abandoned still waiting in the background
    assert [thread for thread in threading.enumerate() if thread.name.startswith("maresim-scheduler")] == []


def test_a_real_scheduler_passes_the_check_and_flies_the_same_rows(short_sweep, tmp_path):
    """The handshake check must not refuse a Dask scheduler: the rows equal those of local processes."""
    from distributed import LocalCluster

    _, table, dispersion = short_sweep
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False, protocol="tcp://",
                      dashboard_address=None) as cluster:
        assert cluster.scheduler_address.startswith("tcp://127.0.0.1:")
        run_sweep(SweepPlan(mission_path=SHORT, runs=6, seed=3, dispersion_path=dispersion), tmp_path / "out",
                  scheduler=cluster.scheduler_address)
    assert pq.read_table(tmp_path / "out" / RUNS_FILE).equals(table)


# --- jobs ------------------------------------------------------------------------------------------


def test_jobs_above_the_limit_or_with_a_cluster_are_refused(tmp_path):
    """--jobs was not capped (16 processes for 2 runs); the limit is 4 per core of this machine."""
    limit = 4 * os.cpu_count()
    for jobs in (limit + 1, 0):
        result = _sweep(str(SHORT), "--runs", "2", "--jobs", str(jobs), "--out", str(tmp_path / "out"))
        assert result.exit_code == 2, result.output
        assert result.output.strip() == (f"maresim: sweep: jobs = {jobs}: must be in [1, {limit}] (4 per core; "
                                         f"this machine has {os.cpu_count()})")
    result = _sweep(str(SHORT), "--runs", "2", "--jobs", "2", "--scheduler", "tcp://127.0.0.1:8786",
                    "--out", str(tmp_path / "out"))
    assert result.exit_code == 2 and "a Dask cluster (scheduler = 'tcp://127.0.0.1:8786') runs its own" in result.output
    assert not (tmp_path / "out").exists()


def _children(pid: int) -> set[int]:
    found: set[int] = set()
    for task in Path(f"/proc/{pid}/task").iterdir():
        found.update(int(child) for child in (task / "children").read_text().split())
    return found


def _alive(pid: int) -> bool:
    """Whether ``pid`` is a live process: one of its threads has not exited (a zombie has: only its exit status
    is left). Its main thread alone is not enough: killed, it is a zombie while the other threads still exit,
    holding the process's files (its folder's lock) until the last is gone."""
    try:
        states = [(task / "stat").read_text().rpartition(")")[2].split()[0]
                  for task in Path(f"/proc/{pid}/task").iterdir()]
    except (FileNotFoundError, ProcessLookupError):
        return False
    return any(state not in ("Z", "X") for state in states)


def test_a_sweep_never_starts_more_workers_than_runs(tmp_path):
    """2 runs with --jobs 4 started 4 processes; now at most one per batch."""
    before = _children(os.getpid())
    seen: list[set[int]] = []

    def count_workers(done, total):
        if done:
            seen.append(_children(os.getpid()) - before)

    run_sweep(SweepPlan(mission_path=SHORT, runs=2, seed=1), tmp_path / "out", jobs=4, progress=count_workers,
              plots=False)
    assert seen and all(1 <= len(workers) <= 2 for workers in seen)


# --- SIGTERM ---------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def station_whole(station_sweep):
    """The table of a whole sweep of 20 runs (seed 11) of experiment D on 2 jobs, the sweep the signal tests
    cut: STATION_PLAN, swept once a session (tests/conftest.py, shared with test_sweep.py)."""
    outcome, table = station_sweep
    assert outcome.out_dir / RUNS_FILE == outcome.table_path
    assert table.num_rows == STATION_PLAN.runs
    return table


STATION_PLAN = SweepPlan(mission_path=STATION, runs=20, seed=11)


def _sweep_in_a_process(out: Path) -> tuple[subprocess.Popen, set[int]]:
    """``maresim sweep`` of STATION_PLAN on 2 jobs in a process of its own, once its first part is on disk
    (polled, with a bound): the process and its workers then."""
    process = subprocess.Popen([sys.executable, "-m", "maresim.cli", "sweep", str(STATION), "--runs", "20",
                                "--seed", "11", "--jobs", "2", "--out", str(out)],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + PATIENCE  # a bound on the wait only; nothing is timed
    while not list((out / PARTS_FOLDER).glob("part-*.parquet")):
        assert process.poll() is None and time.monotonic() < deadline, "no part was written"
        time.sleep(0.02)
    return process, _children(process.pid)


def test_sigterm_stops_the_workers_keeps_the_parts_and_exits_143(station_whole, tmp_path):
    """SIGTERM orphaned the sweep's workers (alive a minute later). Now: exit 143, one line, no worker
    left, the parts kept, and --resume completes the table of a whole sweep."""
    from maresim.campaign.sweep import completed_indices

    out = tmp_path / "out"
    process, workers = _sweep_in_a_process(out)
    process.send_signal(signal.SIGTERM)
    stdout, stderr = process.communicate(timeout=PATIENCE)
    assert process.returncode == 143, (stdout, stderr)
    assert len(workers) == 2
    assert [pid for pid in workers if _alive(pid)] == []
    assert stderr == f"maresim: sweep stopped by SIGTERM; the runs written so far are kept in {out}: --resume flies the rest\n"
    kept = completed_indices(out)
    assert 1 <= len(kept) < 20 and not (out / RUNS_FILE).exists()
    outcome = run_sweep(STATION_PLAN, out, jobs=2, resume=True, plots=False)
    assert outcome.computed == 20 - len(kept)
    assert pq.read_table(out / RUNS_FILE).equals(station_whole)


def test_a_sigkilled_sweep_leaves_no_worker_holding_its_folder(station_whole, tmp_path):
    """A SIGKILL cannot be handled: the workers idled on forever, holding the folder's lock they had
    inherited, so every --resume was refused ('being written by another maresim process'). Now they die
    with the main process, and --resume completes the table."""
    out = tmp_path / "out"
    process, workers = _sweep_in_a_process(out)
    process.kill()
    process.wait(PATIENCE)  # not communicate(): an orphaned worker would hold the pipes open
    process.stdout.close()
    process.stderr.close()
    deadline = time.monotonic() + PATIENCE  # the kernel signals them as the main process dies; a bound only
    while any(_alive(pid) for pid in workers):
        assert time.monotonic() < deadline, f"workers {sorted(pid for pid in workers if _alive(pid))} outlived the sweep"
        time.sleep(0.02)
    assert len(workers) == 2
    run_sweep(STATION_PLAN, out, jobs=2, resume=True, plots=False)
    assert pq.read_table(out / RUNS_FILE).equals(station_whole)


# --- the output folder -----------------------------------------------------------------------------


def test_out_naming_a_file_is_one_line_and_exit_2(tmp_path):
    target = tmp_path / "a_file"
    target.write_text("not a folder")
    result = _sweep(str(SHORT), "--runs", "2", "--out", str(target))
    assert result.exit_code == 2, result.output
    assert result.output.strip() == f"maresim: output folder {target}: is a file, not a folder"
    assert target.read_text() == "not a folder"


def test_a_second_sweep_into_a_folder_in_use_is_refused_and_changes_nothing(short_sweep, tmp_path):
    """While a sweep holds its folder, another one (even --resume of the same plan) is refused with exit 2
    and neither writes a part nor touches the folder's files."""
    from maresim.output_folder import OutputFolder

    out, _, dispersion = short_sweep
    copy = tmp_path / "copy"
    shutil.copytree(out, copy)
    (copy / RUNS_FILE).unlink()  # runs missing: a resume would fly them
    before = _snapshot(copy)
    with OutputFolder(copy):  # the first sweep, holding the folder
        result = _sweep(str(SHORT), "--runs", "6", "--seed", "3", "--disperse", str(dispersion), "--out", str(copy),
                        "--resume")
    assert result.exit_code == 2, result.output
    assert result.output.strip() == f"maresim: {copy}: is being written by another maresim process"
    assert _snapshot(copy) == before


def test_a_full_disk_ends_the_sweep_with_one_line_and_exit_1(monkeypatch, tmp_path):
    """A write that fails (ENOSPC) is one line naming the file, not a traceback; the plan record stays."""
    import pyarrow.parquet

    def full(*args, **kwargs):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(pyarrow.parquet, "write_table", full)
    result = _sweep(str(SHORT), "--runs", "2", "--jobs", "1", "--out", str(tmp_path / "out"))
    assert result.exit_code == 1, result.output
    line = result.output.strip()
    assert line.startswith(f"maresim: could not write {tmp_path / 'out' / PARTS_FOLDER}/part-0000000.parquet: ")
    assert line.endswith("No space left on device") and "\n" not in line
    assert (tmp_path / "out" / PLAN_FILE).exists()
