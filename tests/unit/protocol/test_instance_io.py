import json

import pytest

from tendernet.agent.catalog import load_instance, shipped_names
from tendernet.protocol.instance import InstanceError, decode_instance, decode_plan, encode

GOOD = {"name": "t", "metric": "euclidean",
        "robots": [{"id": "R1", "start": [0, 0], "speed": 0.5, "capabilities": {"move": 1}}],
        "tasks": [{"id": "a", "at": [1, 1], "requires": {"move": 1}}]}


def _bytes(doc) -> bytes:
    return json.dumps(doc).encode()


def _mutate(path_fn):
    doc = json.loads(json.dumps(GOOD))
    path_fn(doc)
    return doc


@pytest.mark.parametrize(
    ("change", "where"),
    [
        (lambda d: d["robots"][0].update(speed=-1), "$.robots[0].speed"),
        (lambda d: d["robots"][0].update(start=[0, "x"]), "$.robots[0].start[1]"),
        (lambda d: d["tasks"].append({"id": "a", "at": [2, 2]}), "$.tasks[1].id"),
        (lambda d: d["robots"].append({"id": "R1", "start": [2, 2]}), "$.robots[1].id"),
        (lambda d: d.update(metric="chebyshev"), "$.metric"),
        (lambda d: d["tasks"][0].update(wave=-1), "$.tasks[0].wave"),
        (lambda d: d["tasks"][0].update(at=[1]), "$.tasks[0].at"),
        (lambda d: d.update(robots=[]), "$.robots"),
    ],
)
def test_bad_instances_name_the_json_path(change, where):
    with pytest.raises(InstanceError) as info:
        decode_instance(_bytes(_mutate(change)))
    assert f"at `{where}`" in str(info.value)


def test_nan_coordinates_are_located():
    raw = _bytes(GOOD).replace(b"[1, 1]", b"[1, NaN]")
    with pytest.raises(InstanceError, match=r"not finite.*\$\.tasks\[0\]\.at\[1\]"):
        decode_instance(raw)


def test_not_json_at_all():
    with pytest.raises(InstanceError, match="malformed"):
        decode_instance(b"{robots: ")


def test_plan_with_unknown_robot_or_duplicate_task():
    inst = decode_instance(_bytes(GOOD))
    plan = {"instance": "t", "method": "x", "seed": 0, "routes": {"R9": ["a"]}, "unassigned": [],
            "total_distance": 0, "makespan": 0, "per_robot_distance": {}}
    with pytest.raises(InstanceError, match=r"unknown robot 'R9'.*\$\.routes\.R9"):
        decode_plan(_bytes(plan), inst)
    plan["routes"] = {"R1": ["a"]}
    plan["unassigned"] = ["a"]
    with pytest.raises(InstanceError, match="appears twice"):
        decode_plan(_bytes(plan), inst)
    plan["unassigned"] = []
    plan["routes"] = {"R1": []}
    with pytest.raises(InstanceError, match="missing"):
        decode_plan(_bytes(plan), inst)


def test_unknown_fields_are_tolerated_for_forward_compatibility():
    doc = _mutate(lambda d: d.update(future_field=1))
    assert decode_instance(_bytes(doc)).name == "t"


def test_shipped_examples_load_by_name_and_round_trip():
    assert {"paper-fig10", "paper-fig11", "paper-sec41"} <= set(shipped_names())
    for name in shipped_names():
        inst = load_instance(name)
        assert decode_instance(encode(inst)) == inst


def test_load_instance_errors_name_the_file(tmp_path):
    bad = tmp_path / "broken.json"
    bad.write_text('{"name": "x", "robots": [{"id": "r", "start": [0, 0], "speed": 0}], "tasks": []}')
    with pytest.raises(InstanceError, match=r"broken\.json: .*\$\.robots\[0\]\.speed"):
        load_instance(str(bad))
    with pytest.raises(InstanceError, match="no such file or shipped example"):
        load_instance(str(tmp_path / "nope.json"))


@pytest.mark.parametrize("bad", ["job 1", "a/b", "*", "", "x" * 129])
@pytest.mark.parametrize("k", [0, 1])
def test_a_task_id_the_wire_cannot_carry_fails_at_load_naming_its_path(bad, k):
    doc = _mutate(lambda d: d["tasks"].append({"id": "b", "at": [2, 2]}))
    doc["tasks"][k]["id"] = bad
    with pytest.raises(InstanceError) as info:
        decode_instance(_bytes(doc))
    assert f"at `$.tasks[{k}].id`" in str(info.value)


def test_robot_ids_kinds_and_capability_names_are_wire_ids_too():
    for change, where in [(lambda d: d["robots"][0].update(id="R 1"), "$.robots[0].id"),
                          (lambda d: d["tasks"][0].update(kind="pick/up"), "$.tasks[0].kind"),
                          (lambda d: d["tasks"][0].update(requires={"a b": 1}), "$.tasks[0].requires"),
                          (lambda d: d.update(name="my instance"), "$.name")]:
        with pytest.raises(InstanceError) as info:
            decode_instance(_bytes(_mutate(change)))
        assert f"`{where}`" in str(info.value), where  # a bad dict key: "at `key` in `<path>`"
