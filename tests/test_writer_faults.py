"""No failure of the store writer hangs a run, loses a committed episode or prints a traceback (issue 25).

The writer thread's stop path (commit the pending group, trim an unfinished attempt's rows) is
failed at every step, with a full disk and with a plain bug; ``close()`` must return within
seconds with one clear error, and the store must reopen with every committed episode intact. The
CLI runs end to end, through ``faulty_cli.py`` (monkeypatched store) and on a real, full tmpfs.
"""

from __future__ import annotations

import errno
import os
import shutil
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from conftest import run_cli
from datagen.errors import StoreWriteError, write_failure
from datagen.pipeline import writer as writer_module
from datagen.pipeline.sinks import Streamed
from datagen.pipeline.writer import BackgroundWriter
from datagen.store import durable
from datagen.store.format import EpisodeStore
from test_store_crash import assert_same_dataset

TESTS = Path(__file__).resolve().parent
ATTRS = {"task": "synthetic", "created": "fixed"}
BOUND_S = 10.0  # "within seconds": every close() below must return well inside this


def episode(index: int, n: int = 30) -> tuple[dict[str, np.ndarray], dict]:
    rng = np.random.default_rng(index)
    data = {"action": rng.normal(size=(n, 2)).astype(np.float32),
            "observation.images.c": rng.integers(0, 255, size=(n, 16, 16, 3), dtype=np.uint8)}
    return data, {"seed": index, "success": True, "return": 0.0, "attempt": index}


def stream(writer: BackgroundWriter, index: int, verified: bool = True) -> None:
    """What the one local worker does: frames in blocks during the replay, then keep or leave open."""
    data, meta = episode(index)
    sink = writer.sink().begin(index)
    for lo in range(0, len(data["action"]), 7):
        sink.write({"observation.images.c": data["observation.images.c"][lo:lo + 7]})
    if verified:
        writer.submit({"action": data["action"]}, meta, Streamed())


def close_within_bound(writer: BackgroundWriter) -> BaseException | None:
    """``writer.close()`` in a helper thread (a hang fails the test instead of freezing it); what it raised."""
    outcome: list[BaseException | None] = []

    def close() -> None:
        try:
            writer.close()
            outcome.append(None)
        except BaseException as exc:
            outcome.append(exc)

    closer = threading.Thread(target=close, daemon=True)
    closer.start()
    closer.join(BOUND_S)
    assert outcome, f"BackgroundWriter.close() still waiting after {BOUND_S:.0f} s"
    return outcome[0]


def enospc(*args: object, **kwargs: object) -> None:
    raise OSError(errno.ENOSPC, "No space left on device")


def test_a_full_disk_in_abort_on_close_is_one_error_not_a_hang(tmp_path):
    """The issue's 10-line reproduction: it used to wait in close() forever."""
    store = EpisodeStore.create(tmp_path / "s.zarr", ATTRS)
    writer = BackgroundWriter(store)
    writer.sink().begin(0).write({"action": np.zeros((30, 2), np.float32)})
    store.abort_episode = enospc
    error = close_within_bound(writer)
    assert isinstance(error, StoreWriteError), error
    assert "No space left on device" in str(error) and "free space, then rerun with --resume" in str(error)
    assert "dropping the rows of an unfinished attempt" in str(error)


#: The steps of the stop path: (class, method) made to fail, and the episodes committed after it.
STOP_STEPS = {
    "commit": ((EpisodeStore, "commit_episodes"), 1),
    "abort": ((EpisodeStore, "abort_episode"), 3),
    "trim": ((EpisodeStore, "_trim_tail"), 3),
    "fsync": ((durable.Journal, "sync"), 1),
}


@pytest.mark.parametrize("error", [OSError(errno.ENOSPC, "No space left on device"),
                                   OSError(errno.EROFS, "Read-only file system"), RuntimeError("a bug")],
                         ids=["ENOSPC", "EROFS", "bug"])
@pytest.mark.parametrize("step", STOP_STEPS)
def test_a_failure_at_any_step_of_the_stop_path_ends_the_writer_and_keeps_the_committed(
        tmp_path, monkeypatch, step, error):
    path = tmp_path / "s.zarr"
    with EpisodeStore.create(path, ATTRS) as store:
        store.add_episode(*episode(0))
    monkeypatch.setattr(writer_module, "GROUP_COMMIT_S", 60.0)  # episodes 1 and 2 wait for the stop
    store = EpisodeStore.open(path, "r+")
    writer = BackgroundWriter(store)
    stream(writer, 1)
    stream(writer, 2)
    stream(writer, 3, verified=False)  # an unfinished attempt: its rows are open at the stop
    (owner, name), committed = STOP_STEPS[step]
    calls = []

    def fail(*args: object, **kwargs: object) -> None:
        calls.append(name)
        raise error

    monkeypatch.setattr(owner, name, fail)
    raised = close_within_bound(writer)
    assert calls, f"the stop path never reached {name}"
    if isinstance(error, OSError):
        assert isinstance(raised, StoreWriteError) and raised.__cause__ is error, raised
        assert error.strerror in str(raised) and "--resume" in str(raised)
    else:
        assert raised is error
    monkeypatch.undo()
    store.close()
    with EpisodeStore.open(path, "r+") as reopened:  # a writer's open repairs the torn tail
        assert reopened.n_episodes == committed
        for index in range(committed):
            got = reopened.get_episode(index)
            for key, value in episode(index)[0].items():
                np.testing.assert_array_equal(got[key], value, err_msg=key)


def test_close_gives_up_on_a_writer_thread_that_makes_no_progress(tmp_path, monkeypatch):
    monkeypatch.setattr(writer_module, "STALL_S", 1.0)
    release = threading.Event()
    monkeypatch.setattr(EpisodeStore, "abort_episode", lambda self: release.wait(60))  # a hung file system
    store = EpisodeStore.create(tmp_path / "s.zarr", ATTRS)
    writer = BackgroundWriter(store)
    stream(writer, 0, verified=False)
    start = time.monotonic()
    error = close_within_bound(writer)
    assert isinstance(error, StoreWriteError) and "no progress for 1 s" in str(error), error
    assert time.monotonic() - start < 5
    release.set()


def test_a_submit_to_a_stuck_writer_gives_up_and_close_does_not_wait_again(tmp_path, monkeypatch):
    monkeypatch.setattr(writer_module, "STALL_S", 1.0)
    release = threading.Event()
    store = EpisodeStore.create(tmp_path / "s.zarr", ATTRS)
    monkeypatch.setattr(store, "begin_episode", lambda: release.wait(60))  # the first rows never land
    writer = BackgroundWriter(store, depth=1)
    start = time.monotonic()
    with pytest.raises(StoreWriteError, match="no progress for 1 s"):
        for index in range(10):  # the queue fills behind the stuck thread
            stream(writer, index)
    assert close_within_bound(writer) is None and time.monotonic() - start < 5
    release.set()


def test_after_an_error_the_writer_drains_its_queue_so_a_submit_never_blocks(tmp_path, monkeypatch):
    store = EpisodeStore.create(tmp_path / "s.zarr", ATTRS)
    writer = BackgroundWriter(store, depth=1)
    monkeypatch.setattr(store, "begin_episode", enospc)
    raised = []

    def produce() -> None:  # more messages than the queue holds: each must be taken off
        try:
            for index in range(20):
                stream(writer, index)
        except StoreWriteError as exc:
            raised.append(exc)

    producer = threading.Thread(target=produce, daemon=True)
    producer.start()
    producer.join(BOUND_S)
    assert raised and "writing streamed frames" in str(raised[0]), "the producer was not told"
    assert close_within_bound(writer) is None  # raised once; the stop has nothing more to say


# ------------------------------------------------------------------ the CLI, end to end
PUSHT = ("run", "-t", "pusht", "--cameras", "none", "--seed", "3")
PLAN_LINES = ("plan: ", "estimate: ")  # what `datagen run` says before its progress lines (issue 24)


def faulty_run(fault: str, code: str, *args: str) -> tuple[subprocess.CompletedProcess, float]:
    start = time.monotonic()
    result = subprocess.run([sys.executable, str(TESTS / "faulty_cli.py"), fault, code, *args],
                            capture_output=True, text=True, timeout=120)
    return result, time.monotonic() - start


def assert_one_disk_error_line(result: subprocess.CompletedProcess, *needles: str) -> None:
    """Exit 2, no traceback: the plan and progress lines of a log (stderr is no terminal here), then one error
    line."""
    lines = [line for line in result.stderr.splitlines() if line.strip() and not line.startswith(PLAN_LINES)]
    assert result.returncode == 2, (result.returncode, result.stderr)
    assert "Traceback" not in result.stderr, result.stderr
    *progress, error = lines
    assert all(" verified" in line and " attempted" in line for line in progress), result.stderr
    assert error.startswith("datagen: error: ") and "the store keeps every episode committed" in error
    for needle in needles:
        assert needle in error, error


@pytest.mark.parametrize("fault, code, workers, failed", [
    ("stop:commit", "ENOSPC", 1, "committing the last verified episodes"),
    ("stop:commit,abort", "ENOSPC", 1, "committing the last verified episodes"),  # then the drop fails
    ("stop:commit,trim", "ENOSPC", 1, "committing the last verified episodes"),
    ("stop:fsync", "ENOSPC", 1, "committing the last verified episodes"),  # and the attempts update after it
    ("stop:attrs", "EROFS", 1, "recording the attempt count"),  # every episode committed; zarr names no file
    ("after:3", "ENOSPC", 2, "committing an episode"),  # a spool copy, and every write after it
    # A group commit, or with every episode in the last group the attempts update: timing decides.
    ("after:2", "EROFS", 1, "failed: Read-only file system"),
])
def test_a_refused_write_is_one_error_line_exit_2(tmp_path, fault, code, workers, failed):
    path = tmp_path / "s.zarr"
    args = (*PUSHT, "-n", "8", "--workers", str(workers), "-o", str(path))
    result, seconds = faulty_run(fault, code, *args)
    remedy = "free space" if code == "ENOSPC" else "make it writable"
    assert_one_disk_error_line(result, failed, os.strerror(getattr(errno, code)), str(path),
                               f"{remedy}, then rerun with --resume")
    assert seconds < 60, seconds  # startup and a few PushT episodes; a hang is caught by the timeout
    committed = EpisodeStore.open(path).n_episodes  # a group commit may take it past the fault's N
    # A stop fault fails the commit of the episodes pending at the end: the first one was committed at
    # once (the plan line measures its bytes on disk), the others wait in the stretched group window.
    if fault.startswith("after:"):
        assert committed >= int(fault[6:]), committed
    else:
        assert committed == (8 if fault == "stop:attrs" else 1), committed
    if workers == 2:  # the advice holds: once the disk takes writes again, --resume finishes the store
        run_cli(*args, "--resume", check=True)  # (the tmpfs test below verifies such a store too)
        assert EpisodeStore.open(path).n_episodes == 8


@pytest.mark.parametrize("code, remedy", [
    (errno.ENOSPC, "free space"), (errno.EDQUOT, "free space (or raise the quota)"),
    (errno.EROFS, "make it writable"), (errno.EACCES, "make it writable"), (errno.EIO, None),
])
def test_each_refusal_gets_its_remedy_and_other_os_errors_none(code, remedy):
    error = StoreWriteError.refused("committing", OSError(code, os.strerror(code), "/x/s.zarr/zarr.json"))
    if remedy is None:
        assert error is None  # an I/O error is no user's doing: it keeps its traceback
    else:
        assert str(error).startswith(f"committing failed: {os.strerror(code)} (/x/s.zarr/zarr.json)")
        assert f"{remedy}, then rerun with --resume" in str(error)


def test_the_first_refused_write_is_reported_not_the_cleanup_that_failed_after_it():
    first = StoreWriteError.refused("committing an episode", OSError(errno.ENOSPC, "No space left on device"))
    try:
        try:
            raise first
        finally:
            raise OSError(errno.ENOSPC, "No space left on device", "zarr.json")  # the attempts update
    except OSError as last:
        assert write_failure(last) is first
    assert "writing the store failed" in str(write_failure(OSError(errno.EROFS, "Read-only file system")))
    assert write_failure(OSError(errno.EIO, "Input/output error")) is None


def _tmpfs_available() -> bool:
    """Whether this user may mount a tmpfs in a mount namespace of its own (root, or user namespaces)."""
    if shutil.which("unshare") is None:
        return False
    probe = subprocess.run(["unshare", "--user", "--map-root-user", "--mount", "sh", "-c",
                            "mount -t tmpfs -o size=1m tmpfs /mnt"], capture_output=True)
    return probe.returncode == 0


@pytest.mark.skipif(not _tmpfs_available(),
                    reason="needs unshare and a mount namespace to mount a small tmpfs")
def test_a_real_full_tmpfs_is_one_error_line_then_free_space_and_resume_finish_the_store(tmp_path_factory):
    """The issue's setting: PushT frames on a small tmpfs that fills mid-run (real ENOSPC from the kernel);
    after freeing space, ``--resume`` ends with the bytes of a run that never met a full disk."""
    tmp_path, kept = tmp_path_factory.mktemp("tmpfs"), tmp_path_factory.mktemp("kept") / "s.zarr"
    script = f"""
        mount -t tmpfs -o size=4m tmpfs {tmp_path}
        head -c 3000000 /dev/zero > {tmp_path}/ballast
        {sys.executable} -m datagen run -t pusht -n 12 --seed 4 -o {tmp_path}/s.zarr 2> {tmp_path}/err >/dev/null
        echo "rc=$?"; grep -v '^ *$' {tmp_path}/err | grep -v -e 'verified.*attempted' -e '^plan: ' -e '^estimate: '
        rm {tmp_path}/ballast
        {sys.executable} -m datagen run -t pusht -n 12 --seed 4 -o {tmp_path}/s.zarr --resume >/dev/null 2>&1
        echo "resume rc=$?"
        {sys.executable} -m datagen verify {tmp_path}/s.zarr
        cp -r {tmp_path}/s.zarr {kept}
    """
    result = subprocess.run(["unshare", "--user", "--map-root-user", "--mount", "sh", "-c", script],
                            capture_output=True, text=True, timeout=300)
    out = result.stdout.splitlines()
    assert out[0] == "rc=2", result.stdout + result.stderr
    assert len(out) >= 3 and out[1].startswith("datagen: error: ") and "No space left on device" in out[1], out
    assert "free space, then rerun with --resume" in out[1] and out[2] == "resume rc=0", out
    assert any("verified 12/12" in line for line in out), out
    reference = kept.parent / "reference.zarr"
    subprocess.run([sys.executable, "-m", "datagen", "run", "-t", "pusht", "-n", "12", "--seed", "4", "-o",
                    str(reference)], check=True, capture_output=True)
    assert_same_dataset(kept, reference)


def test_the_remedy_names_what_each_command_has():
    error = StoreWriteError.refused("writing x", OSError(errno.ENOSPC, "No space left on device"))
    assert error is not None
    assert error.for_command("run").endswith("free space, then rerun with --resume")
    assert error.for_command("dagger") == str(error)
    assert error.for_command("repair").endswith("free space, then run datagen repair again")
    assert error.for_command("export").endswith("free space, then run datagen export again with --overwrite")
    assert error.for_command("card").endswith("free space, then run datagen card again")
    for command in ("repair", "export", "merge", "render", "eval", "card", "video"):
        assert "--resume" not in error.for_command(command), command


@pytest.mark.skipif(not _tmpfs_available(),
                    reason="needs unshare and a mount namespace to mount a small tmpfs")
def test_export_and_card_onto_a_read_only_disk_are_one_line_that_names_their_own_remedy(tmp_path):
    store = tmp_path / "s.zarr"
    run_cli("run", "-t", "pusht", "-n", "1", "--cameras", "none", "-o", str(store), check=True)
    disk = tmp_path / "disk"
    disk.mkdir()
    script = f"""
        mount -t tmpfs -o size=4m tmpfs {disk}
        mount -o remount,ro {disk}
        {sys.executable} -m datagen export {store} --out {disk}/dp.zarr --format diffusion-policy; echo "rc=$?"
        {sys.executable} -m datagen card {store} -o {disk}/card; echo "rc=$?"
    """
    result = subprocess.run(["unshare", "--user", "--map-root-user", "--mount", "sh", "-c", script],
                            capture_output=True, text=True, timeout=300)
    assert result.stdout.splitlines() == ["rc=2", "rc=2"], result.stdout + result.stderr
    lines = [line for line in result.stderr.splitlines() if line.startswith("datagen: error: ")]
    assert len(lines) == 2 and "Traceback" not in result.stderr, result.stderr
    assert "Read-only file system" in lines[0] and lines[0].endswith("then run datagen export again with --overwrite")
    assert lines[1].endswith("make it writable, then run datagen card again"), lines[1]
    assert "--resume" not in result.stderr
