"""The optional ``objective`` of the instance format and the fleet file: default makespan,
a bad value is one line naming its path; the plan says which objective it minimised."""

from __future__ import annotations

import json

import pytest

from tendernet.agent.catalog import load_instance
from tendernet.agent.planner import PlanOptions, plan_instance
from tendernet.protocol.fleet import FleetError, load_fleet
from tendernet.protocol.instance import InstanceError, decode_instance, decode_plan, encode

DOC = {"name": "t", "robots": [{"id": "R1", "start": [0, 0]}, {"id": "R2", "start": [5, 0]}],
       "tasks": [{"id": "a", "at": [1, 1]}, {"id": "b", "at": [4, 1], "service_s": 3.0}]}
FLEET = '''name = "f"
{extra}
[[robots]]
id = "a"
start = [0.0, 0.0]
listen = "tcp/127.0.0.1:7501"
'''


def instance(**kw) -> bytes:
    return json.dumps({**DOC, **kw}).encode()


def test_the_instance_objective_defaults_to_makespan_and_round_trips():
    assert decode_instance(instance()).objective == "makespan"
    inst = decode_instance(instance(objective="distance"))
    assert inst.objective == "distance"
    assert decode_instance(encode(inst)).objective == "distance"


@pytest.mark.parametrize("bad", ["fastest", "Makespan", 1, None])
def test_a_bad_instance_objective_names_its_path(bad):
    with pytest.raises(InstanceError) as info:
        decode_instance(instance(objective=bad))
    assert "at `$.objective`" in str(info.value) and "\n" not in str(info.value)


def test_a_bad_instance_objective_in_a_file_is_one_line_naming_the_file(tmp_path):
    path = tmp_path / "inst.json"
    path.write_bytes(instance(objective="speed"))
    with pytest.raises(InstanceError, match=r"inst\.json: .*\$\.objective"):
        load_instance(str(path))


def test_the_instance_objective_is_what_a_plan_minimises_unless_told_otherwise():
    inst = decode_instance(instance(objective="distance"))
    assert plan_instance(inst, "aga-cnp", 0)[0].objective == "distance"
    assert plan_instance(inst, "aga-cnp", 0, PlanOptions(objective="makespan"))[0].objective == "makespan"
    assert plan_instance(decode_instance(instance()), "aga-cnp", 0)[0].objective == "makespan"
    assert plan_instance(inst, "auction", 0)[0].objective == ""  # the baselines have no objective


def test_the_plan_reports_both_totals_the_variance_and_the_objective():
    inst = decode_instance(instance())
    plan = plan_instance(inst, "aga-cnp", 0)[0]
    back = decode_plan(encode(plan), inst)
    assert back.objective == "makespan"
    per = list(back.per_robot_distance.values())
    mean = sum(per) / len(per)
    assert back.distance_variance == pytest.approx(sum((v - mean) ** 2 for v in per) / len(per), abs=1e-6)
    assert back.makespan_s == pytest.approx(max(back.per_robot_time_s.values()))
    assert back.total_distance == pytest.approx(sum(per), abs=1e-5)
    old = json.loads(encode(plan))
    del old["objective"], old["distance_variance"]  # a plan written before the fields existed
    assert decode_plan(json.dumps(old).encode(), inst).objective == ""


def test_the_fleet_objective_defaults_to_makespan(tmp_path):
    path = tmp_path / "fleet.toml"
    path.write_text(FLEET.format(extra=""))
    assert load_fleet(path).objective == "makespan"
    path.write_text(FLEET.format(extra='objective = "distance"'))
    assert load_fleet(path).objective == "distance"


@pytest.mark.parametrize("bad", ['"fastest"', "1", '"blend"'])
def test_a_bad_fleet_objective_is_one_line_naming_the_file_and_path(tmp_path, bad):
    path = tmp_path / "fleet.toml"
    path.write_text(FLEET.format(extra=f"objective = {bad}"))
    with pytest.raises(FleetError) as info:
        load_fleet(path)
    msg = str(info.value)
    assert "\n" not in msg and str(path) in msg and "at `$.objective`" in msg, msg
