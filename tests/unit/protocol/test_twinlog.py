"""The twin's event log and record: typed fields, no string parsing, one-line errors."""

from __future__ import annotations

import pytest

from tendernet.protocol.twinlog import (
    RobotRecord,
    TwinEvent,
    TwinLogError,
    TwinRecord,
    read_events,
    read_record,
    write_events,
    write_record,
)


def test_events_round_trip_with_their_typed_fields(tmp_path):
    path = tmp_path / "events.jsonl"
    events = [TwinEvent(t=1.0, robot="R1", kind="goto", cmd_id="R1.job.1.goto.3", job_id="job.1",
                        target=(2.0, 3.0), length_m=4.25),
              TwinEvent(t=5.0, robot="R1", kind="pick", cmd_id="c", job_id="job.1", pieces=2, dwell_s=11.5)]
    write_events(path, events[:1])
    write_events(path, events[1:])  # appends, as the twin flushes
    back = read_events(path)
    assert back == events
    assert back[0].job_id == "job.1" and back[0].length_m == 4.25 and back[1].dwell_s == 11.5


def test_a_garbled_event_line_names_the_file_and_line(tmp_path):
    path = tmp_path / "events.jsonl"
    path.write_text('{"t": 1, "robot": "a", "kind": "goto"}\n{"t": "late", "robot": "a", "kind": "goto"}\n')
    with pytest.raises(TwinLogError, match=r"events.jsonl:2: not a twin event"):
        read_events(path)


def test_an_unknown_event_kind_is_refused(tmp_path):
    path = tmp_path / "events.jsonl"
    path.write_text('{"t": 1, "robot": "a", "kind": "teleport"}\n')
    with pytest.raises(TwinLogError, match="teleport"):
        read_events(path)


def test_records_round_trip_and_bad_ones_are_one_line(tmp_path):
    rec = TwinRecord(layout="open", t_end=3.0, robots={"a": RobotRecord(radius=0.4, start=(0.0, 1.0))},
                     trails={"a": [(0.0, 0.0, 1.0), (0.5, 0.2, 1.0)]},
                     events=[TwinEvent(t=0.5, robot="a", kind="arrived", cmd_id="x")])
    write_record(tmp_path / "r.json", rec)
    assert read_record(tmp_path / "r.json") == rec
    (tmp_path / "bad.json").write_text('{"layout": "open"}')
    with pytest.raises(TwinLogError, match="not a twin record") as info:
        read_record(tmp_path / "bad.json")
    assert "\n" not in str(info.value)
    with pytest.raises(TwinLogError, match="cannot read"):
        read_record(tmp_path / "missing.json")
