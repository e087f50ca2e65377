"""`vgmvs bench --backend ray`: a local Ray instance (2 CPUs) gives the local backend's results trial for trial;
a bench resumes across backends; a lost worker's trial is run once more, then recorded with its error."""

import csv
import json
from pathlib import Path

import pytest

ray = pytest.importorskip("ray")

from vgmvs.bench import run_bench, strip_timing  # noqa: E402
from vgmvs.bench.engine import CRASH_ENV, LOG_NAME, read_log  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
KINEMATIC = ROOT / "configs" / "bench" / "kinematic.yaml"


@pytest.fixture(scope="module")
def local_ray():
    """One local Ray instance for the module (starting one takes seconds)."""
    ray.init(num_cpus=2, include_dashboard=False, logging_level="WARNING")
    yield
    ray.shutdown()


def _results(out: Path) -> dict:
    return strip_timing(json.loads((out / "results.json").read_text()))


def _steps(out: Path) -> dict[str, list[dict]]:
    """Every steps.csv, less its wall-time columns (estimate_ms, tick_ms)."""
    def rows(p: Path) -> list[dict]:
        return [{k: v for k, v in r.items() if k not in ("estimate_ms", "tick_ms")} for r in csv.DictReader(p.open())]

    return {p.relative_to(out).as_posix(): rows(p) for p in sorted((out / "trials").rglob("steps.csv"))}


@pytest.fixture(scope="module")
def local_kinematic(tmp_path_factory):
    """configs/bench/kinematic.yaml at 5 trials per cell (30 trials) on the local backend."""
    out = tmp_path_factory.mktemp("local") / "bench"
    run_bench(KINEMATIC, out, trials=5)
    return out


def test_ray_backend_equals_local_trial_for_trial(local_ray, local_kinematic, tmp_path):
    """Same seeds, same numbers: results.json (less wall times), every steps.csv, the table's main part."""
    out = tmp_path / "ray"
    outcome = run_bench(KINEMATIC, out, trials=5, backend="ray")
    assert outcome.ran == 30 and outcome.errors == 0
    a, b = _results(local_kinematic), _results(out)
    assert [t["id"] for t in a["trials"]] == [t["id"] for t in b["trials"]] and len(b["trials"]) == 30
    for ta, tb in zip(a["trials"], b["trials"]):
        assert ta == tb, ta["id"]
    assert a == b
    assert sum(t["converged"] for t in b["trials"]) >= 20  # the oracle methods do converge: the numbers mean something
    assert _steps(local_kinematic) == _steps(out) and len(_steps(out)) == 30
    tables = [(d / "table.md").read_text().split("## Spread")[0] for d in (local_kinematic, out)]
    assert tables[0] == tables[1]
    assert {p.name for p in out.iterdir()} >= {"results.json", "table.md", "table.csv", "README.md", LOG_NAME,
                                               "bench.json", "fig3_kinematic_large.png"}


def test_resume_across_backends(local_ray, local_kinematic, tmp_path):
    """A bench interrupted on one backend resumes on the other and ends with the same results."""
    for first, second in (("local", "ray"), ("ray", "local")):
        out = tmp_path / f"{first}_then_{second}"
        run_bench(KINEMATIC, out, trials=5, backend=first, methods=["oracle_noisy"])
        lines = (out / LOG_NAME).read_text().splitlines()
        kept = lines[:4]  # as if interrupted after 4 of its 10 trials
        (out / LOG_NAME).write_text("\n".join(kept) + "\n")
        (out / "results.json").unlink()
        resumed = run_bench(KINEMATIC, out, trials=5, backend=second, methods=["oracle_noisy"], resume=True)
        assert resumed.ran == 6
        mine = _results(out)["trials"]
        ref = [t for t in _results(local_kinematic)["trials"] if t["method"] == "oracle_noisy"]
        assert mine == ref


def test_lost_worker_is_retried_once_then_recorded(local_ray, local_kinematic, tmp_path, monkeypatch):
    """A worker that dies once: the trial runs again and equals the local one. One that always dies: recorded
    as reason "error" with Ray's error after 2 attempts, the other trials intact, and --resume runs it again."""
    once, always = "kinematic/small/oracle/1", "kinematic/large/oracle/0!"
    monkeypatch.setenv(CRASH_ENV, f"{once},{always}")
    out = tmp_path / "crash"
    outcome = run_bench(KINEMATIC, out, trials=2, backend="ray", methods=["oracle"])
    assert outcome.ran == 4 and outcome.errors == 1
    trials = {t["id"]: t for t in json.loads((out / "results.json").read_text())["trials"]}
    lost = trials["kinematic/large/oracle/0"]
    assert lost["reason"] == "error" and lost["attempts"] == 2 and "after 2 attempts" in lost["error"]
    assert "Worker" in lost["error"] or "worker" in lost["error"]
    ref = {t["id"]: t for t in _results(local_kinematic)["trials"]}
    assert strip_timing(trials[once]) == ref[once]
    assert len(read_log(out / LOG_NAME)) == 4  # every trial has its line, none dropped

    monkeypatch.delenv(CRASH_ENV)
    again = run_bench(KINEMATIC, out, trials=2, backend="ray", methods=["oracle"], resume=True)
    assert again.ran == 1 and again.errors == 0
    rerun = {t["id"]: t for t in again.results["trials"]}["kinematic/large/oracle/0"]
    assert strip_timing(rerun) == ref["kinematic/large/oracle/0"]


def test_cli_backend_ray(local_ray, tmp_path, capsys):
    """`vgmvs bench CONFIG --backend ray` runs (on the initialised Ray) and prints the table; --address alone
    is refused."""
    from vgmvs.cli import main

    rc = main(["bench", str(KINEMATIC), "--trials", "1", "--backend", "ray", "--out", str(tmp_path / "k"),
               "--no-progress"])
    assert rc == 0
    assert "| Kinematic |" in capsys.readouterr().out
    assert main(["bench", str(KINEMATIC), "--address", "auto", "--out", str(tmp_path / "x")]) == 2
    assert "--backend ray" in capsys.readouterr().err
