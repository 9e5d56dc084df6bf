"""The command line, in-process through ``main`` (as the console script calls it)."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from tendernet.agent.cli import main
from tendernet.protocol.instance import decode_instance, decode_plan


def run(capsys, *args: str) -> tuple[int, str, str]:
    code = main(list(args))
    cap = capsys.readouterr()
    return code, cap.out, cap.err


def test_plan_json_is_a_valid_plan(capsys, fig10):
    code, out, _ = run(capsys, "plan", "paper-fig10", "--json", "--seed", "1")
    assert code == 0
    plan = decode_plan(out.encode(), fig10)
    assert plan.method == "aga-cnp" and plan.seed == 1
    assert plan.total_distance <= 46.4


def test_plan_table_and_plot(capsys, tmp_path):
    png = tmp_path / "routes.png"
    code, out, _ = run(capsys, "plan", "paper-fig10", "--method", "auction", "--plot", str(png))
    assert code == 0
    assert "total distance 69.99" in out
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_plan_by_path(capsys, tmp_path, fig10):
    from tendernet.protocol.instance import encode

    path = tmp_path / "mine.json"
    path.write_bytes(encode(fig10))
    code, out, _ = run(capsys, "plan", str(path), "--method", "cnp", "--json")
    assert code == 0 and json.loads(out)["method"] == "cnp"


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (("plan", "paper-fig10", "--method", "magic"), "'magic' is not one of"),
        (("plan", "no-such-thing"), "no such file or shipped example"),
        (("plan", "paper-fig10", "--population", "0"), "--population"),
        (("plan",), "Missing argument"),
        (("plan", "paper-fig10", "--frobnicate"), "No such option"),
        (("experiment", "fig99"), "fig99"),
        (("experiment", "fig10", "--populations", "5"), "only fig7"),
        (("experiment", "fig7", "--populations", "a,b"), "not a list of integers"),
        (("bench", "--sizes", "3by24"), "expected RxT"),
        (("bench", "--metric", "chebyshev"), "unknown metric"),
    ],
)
def test_user_mistakes_get_one_line(capsys, args, needle):
    code, _, err = run(capsys, *args)
    assert code == 2
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1, err
    assert lines[0].startswith("tendernet: error:") and needle in lines[0]
    assert "Traceback" not in err


def test_malformed_instance_file_one_line(capsys, tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text('{"name": "x", "robots": [{"id": "r", "start": [0, 0]}], '
                   '"tasks": [{"id": "t", "at": [1, NaN]}]}')
    code, _, err = run(capsys, "plan", str(bad))
    assert code == 2
    assert err.strip().count("\n") == 0
    assert "bad.json" in err and "$.tasks[0].at[1]" in err


def test_examples_lists_the_shipped_instances(capsys):
    code, out, _ = run(capsys, "examples")
    assert code == 0 and "paper-fig10" in out and "paper-sec41" in out


def test_experiment_fig11_writes_maps_and_numbers(capsys, tmp_path):
    code, _, _ = run(capsys, "experiment", "fig11", "--out", str(tmp_path))
    assert code == 0
    data = json.loads((tmp_path / "fig11.json").read_text())
    assert data["task_30_holder"] == "Robot1"
    for name in ("fig11a.png", "fig11b.png", "fig11c.png"):
        assert (tmp_path / name).stat().st_size > 10_000


def test_bench_small(capsys, tmp_path):
    out_json = tmp_path / "bench.json"
    code, _, _ = run(capsys, "bench", "--sizes", "3x24", "--metric", "euclidean", "--no-ortools",
                       "--json", str(out_json))
    assert code == 0
    rows = json.loads(out_json.read_text())["rows"]
    assert {r["method"] for r in rows} >= {"aga-cnp", "aga-cnp+paper-only", "sga-cnp", "auction", "cnp"}
    assert all(r["total_distance"] > 0 for r in rows)


def test_console_script_is_installed(tmp_path):
    """The README's entry point, as a user runs it: the ``tendernet`` script ``[project.scripts]`` installs."""
    script = Path(sys.executable).parent / "tendernet"
    if not script.exists():
        found = shutil.which("tendernet")
        if found is None:
            pytest.skip("no installed tendernet console script (not an editable/regular install)")
        script = Path(found)
    res = subprocess.run([str(script), "plan", "paper-fig10", "--json"], capture_output=True, text=True,
                         timeout=120, cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    fig10 = decode_instance(open_shipped("paper-fig10"))
    assert decode_plan(res.stdout.encode(), fig10).total_distance <= 46.4
    bad = subprocess.run([str(script), "plan", "no-such-thing"], capture_output=True, text=True, timeout=120,
                         cwd=tmp_path)
    assert bad.returncode == 2 and bad.stderr.startswith("tendernet: error:")  # main()'s code, through _entry


BAD_IDS = ["job 1", "a/b"]


def instance_with_task_id(tmp_path, task_id: str) -> Path:
    path = tmp_path / "ids.json"
    path.write_text(json.dumps({"name": "ids", "robots": [{"id": "R1", "start": [0, 0]}, {"id": "R2", "start": [1, 1]}],
                                "tasks": [{"id": "ok", "at": [1, 0]}, {"id": task_id, "at": [2, 0]}]}))
    return path


@pytest.mark.parametrize("task_id", BAD_IDS)
def test_plan_refuses_a_task_id_the_wire_cannot_carry(capsys, tmp_path, task_id):
    code, out, err = run(capsys, "plan", str(instance_with_task_id(tmp_path, task_id)))
    assert code == 2 and out == ""
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and "`$.tasks[1].id`" in lines[0] and "ids.json" in lines[0], err


@pytest.mark.parametrize("task_id", BAD_IDS)
def test_negotiate_refuses_it_at_load_before_any_agent_starts(capsys, tmp_path, monkeypatch, task_id):
    import tendernet.agent.runtime.negotiate as negotiation

    def must_not_run(*_a, **_k):
        raise AssertionError("negotiate started a fleet for an instance it should have refused")

    monkeypatch.setattr(negotiation, "negotiate", must_not_run)
    monkeypatch.setattr(subprocess, "Popen", must_not_run)
    # refused by the load itself: the only wait (the negotiation, --timeout-s) is the stub that fails
    code, _, err = run(capsys, "negotiate", str(instance_with_task_id(tmp_path, task_id)), "--timeout-s", "5")
    assert code == 2
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and "`$.tasks[1].id`" in lines[0], err


def open_shipped(name: str) -> bytes:
    from importlib import resources

    return resources.files("tendernet.agent.examples").joinpath(f"{name}.json").read_bytes()
