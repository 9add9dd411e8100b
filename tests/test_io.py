"""Run logs named by their start time: two runs that end together keep both logs."""

import json
import threading
from datetime import datetime, timezone

from naf_bench.io import write_stamped_json

STARTED = datetime(2026, 12, 24, 9, 13, 47, tzinfo=timezone.utc)


def test_a_second_log_of_the_same_second_is_numbered_and_the_first_kept(tmp_path):
    first = write_stamped_json(tmp_path, "run", STARTED, {"n": 1})
    second = write_stamped_json(tmp_path, "run", STARTED, {"n": 2})
    assert (first.name, second.name) == ("run_2026-12-24T09-13-47Z.json", "run_2026-12-24T09-13-47Z_2.json")
    assert [json.loads(p.read_text())["n"] for p in (first, second)] == [1, 2]
    assert not list(tmp_path.glob(".*.tmp"))  # no temporary file left behind


def test_logs_written_at_the_same_instant_by_many_writers_are_all_kept(tmp_path):
    barrier, paths = threading.Barrier(16), []

    def write(n):
        barrier.wait()  # all pick a name at once, as two processes interrupted together do
        paths.append(write_stamped_json(tmp_path, "run", STARTED, {"n": n}))

    threads = [threading.Thread(target=write, args=(n,)) for n in range(16)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert len(set(paths)) == 16
    assert sorted(json.loads(p.read_text())["n"] for p in tmp_path.glob("run_*.json")) == list(range(16))
