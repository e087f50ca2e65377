"""`vgmvs bench`: metric definitions, the trial plan and its seeds, outputs, resume after a kill."""

import csv
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from vgmvs.bench import (
    BenchConfig,
    best_flags,
    cell_metrics,
    load_bench_config,
    parse_bench_config,
    plan_trials,
    run_bench,
    strip_timing,
)
from vgmvs.bench.engine import ABORT_ENV, LOG_NAME
from vgmvs.bench.report import table_markdown
from vgmvs.config import ConfigError

ROOT = Path(__file__).resolve().parents[1]


def _rec(converged, e_t, e_R, iters, success=None, reason=None):
    return {"converged": converged, "reason": reason or ("converged" if converged else "timeout"), "e_t_mm": e_t,
            "e_R_deg": e_R, "iterations": iters, "success": success}


def test_metrics_average_over_converged_trials_and_rate_over_all():
    """Conv. and Success over all trials; e_t, e_R, Iter. (mean, median, p90) over converged trials only."""
    trials = [
        _rec(True, 1.0, 0.5, 10, success=True),
        _rec(True, 3.0, 1.5, 30, success=False),
        _rec(False, 100.0, 20.0, 1800, success=False, reason="timeout"),  # must not enter the averages
        _rec(False, 50.0, 9.0, 7, success=False, reason="collision"),
    ]
    m = cell_metrics(trials)
    assert m["trials"] == 4 and m["converged"] == 2
    assert m["conv_rate"] == pytest.approx(50.0)
    assert m["e_t_mm"] == pytest.approx(2.0) and m["e_R_deg"] == pytest.approx(1.0)
    assert m["iterations"] == pytest.approx(20.0)
    assert m["success_rate"] == pytest.approx(25.0)  # 1 of 4, the non-converged count as failed tasks
    assert m["e_t_mm_median"] == pytest.approx(2.0) and m["e_t_mm_p90"] == pytest.approx(2.8)
    assert m["e_R_deg_p90"] == pytest.approx(1.4)
    assert m["reasons"] == {"collision": 1, "converged": 2, "timeout": 1}


def test_metrics_without_converged_trials_or_task_check():
    """No converged trial: errors and iterations are not measured (None), the rate is 0; no task check: None."""
    m = cell_metrics([_rec(False, 5.0, 1.0, 12), _rec(False, 6.0, 1.0, 13)])
    assert m["conv_rate"] == 0.0
    assert m["e_t_mm"] is None and m["e_R_deg"] is None and m["iterations"] is None and m["e_t_mm_p90"] is None
    assert m["success_rate"] is None


def test_safety_stops_count_by_the_limit_they_hit_not_by_their_value():
    far = "safety: command is {:.3f} m from the target pose (limit safety.max_distance_m = 0.45)"
    trials = [_rec(False, 9.0, 1.0, 5, reason=far.format(d)) for d in (0.450, 0.451, 0.452)]
    trials.append(_rec(False, 9.0, 1.0, 5, reason="safety: command turns 61.0 deg from the target pose "
                                                   "(limit safety.max_angle_deg = 60)"))
    trials.append(_rec(False, 9.0, 1.0, 5, reason="safety: command leaves the workspace box (z=-0.012)"))
    trials.append(_rec(False, 9.0, 1.0, 5, reason="unreachable"))
    assert cell_metrics(trials)["reasons"] == {"safety: max_distance_m": 3, "safety: max_angle_deg": 1,
                                               "safety: workspace box": 1, "unreachable": 1}


def test_wall_time_per_step_is_weighted_by_steps():
    a, b = _rec(True, 1, 1, 10), _rec(True, 1, 1, 30)
    a["timing"] = {"steps": 10, "ms_per_step_mean": 2.0}
    b["timing"] = {"steps": 30, "ms_per_step_mean": 6.0}
    assert cell_metrics([a, b])["timing"]["ms_per_step_mean"] == pytest.approx(5.0)


def test_best_flags_follow_direction_ties_and_rounding():
    cells = [
        {"conv_rate": 100.0, "e_t_mm": 0.951, "e_R_deg": 0.45, "iterations": 26.64, "success_rate": None},
        {"conv_rate": 100.0, "e_t_mm": 0.949, "e_R_deg": 1.04, "iterations": 23.0, "success_rate": None},
        {"conv_rate": 46.0, "e_t_mm": 32.97, "e_R_deg": 6.47, "iterations": 140.1, "success_rate": None},
    ]
    flags = best_flags(cells)
    assert [f["conv_rate"] for f in flags] == [True, True, False]  # tie: both bold
    assert [f["e_t_mm"] for f in flags] == [True, True, False]  # 0.95 == 0.95 as printed
    assert [f["e_R_deg"] for f in flags] == [True, False, False]
    assert [f["iterations"] for f in flags] == [False, True, False]  # fewer is better
    assert "success_rate" not in flags[0]  # not measured: nothing is bold


def _bench_dict(trials=3, **extra):
    doc = {
        "name": "test bench",
        "seed": 7,
        "loop": {"tau_t_mm": 0.3, "tau_R_deg": 0.3},
        "settings": {"small": {"label": "Small", "perturbation": "small", "trials": trials},
                     "large": {"label": "Large", "perturbation": "large", "trials": trials}},
        "methods": {
            "exact": {"label": "Oracle", "weights": "ground truth", "estimator": {"type": "oracle"}},
            "noisy": {"label": "Oracle + noise", "weights": "ground truth + noise",
                      "estimator": {"type": "oracle", "translation_noise_mm": 0.05, "rotation_noise_deg": 0.02},
                      "reseed_estimator": True},
            "slow": {"label": "Never converges", "estimator": {"type": "oracle", "scale": 0.02},
                     "loop": {"timeout_s": 0.3}},
        },
        "tasks": {"kin": {"label": "Kinematic", "scene": {"type": "kinematic_scene"}, "robot": {"type": "kinematic"},
                          "settings": ["small", "large"], "methods": ["exact", "noisy", "slow"]}},
        "plot": {"task": "kin", "setting": "large", "trial": 0},
    }
    doc.update(extra)
    return doc


def test_plan_gives_every_method_the_same_seeds(registry):
    """Seeds depend on (task, setting, index) only; the estimator's own seed follows the trial seed."""
    bench = parse_bench_config(_bench_dict(trials=3))
    plan = plan_trials(bench, registry)
    assert len(plan) == 2 * 3 * 3
    by = {(t.setting, t.method, t.index): t for t in plan}
    for setting in ("small", "large"):
        for i in range(3):
            seeds = {by[(setting, m, i)].seed for m in ("exact", "noisy", "slow")}
            assert len(seeds) == 1
            assert by[(setting, "noisy", i)].run["estimator"]["seed"] == by[(setting, "noisy", i)].seed
            assert "seed" not in by[(setting, "exact", i)].run["estimator"]  # reseeding is opt-in
    assert len({t.seed for t in plan}) == 6  # distinct across settings and trials
    t = by[("large", "slow", 1)]
    assert t.run["trial"] == {"perturbation": "large", "seed": t.seed, "setting": "none"}
    assert t.run["loop"] == {"tau_t_mm": 0.3, "tau_R_deg": 0.3, "timeout_s": 0.3}  # bench loop + method loop
    assert len(plan_trials(bench, registry, trials=1, methods=["exact"])) == 2


def test_plan_substitutes_task_and_applies_overrides(registry):
    doc = _bench_dict(trials=1)
    doc["methods"]["exact"]["estimator"]["translation_bias_mm"] = [0.0, 0.0, 0.0]
    doc["methods"]["exact"]["weights"] = "artifacts/{task}/sim3.json"
    doc["tasks"]["kin"]["overrides"] = {"noisy": {"estimator": {"translation_noise_mm": 0.5}, "loop": {"rate_hz": 10}}}
    plan = plan_trials(parse_bench_config(doc), registry)
    noisy = next(t for t in plan if t.method == "noisy")
    assert noisy.run["estimator"]["translation_noise_mm"] == 0.5 and noisy.run["loop"]["rate_hz"] == 10
    assert noisy.run["estimator"]["rotation_noise_deg"] == 0.02  # the rest of the method is kept


def test_bad_bench_configs_fail_clearly(registry):
    doc = _bench_dict()
    doc["tasks"]["kin"]["methods"].append("missing")
    with pytest.raises(ConfigError, match="unknown method 'missing'"):
        parse_bench_config(doc)
    doc = _bench_dict()
    doc["methods"]["exact"]["estimator"] = {"type": "no_such_estimator"}
    with pytest.raises(ConfigError, match="no_such_estimator.*available estimators: .*oracle"):
        plan_trials(parse_bench_config(doc), registry)
    doc = _bench_dict()
    doc["methods"]["noisy"]["estimator"]["noise"] = 1
    with pytest.raises(ConfigError, match="methods.noisy.*estimator.noise: unknown field"):
        plan_trials(parse_bench_config(doc), registry)
    with pytest.raises(ConfigError, match="--methods: unknown method 'nope'"):
        plan_trials(parse_bench_config(_bench_dict()), registry, methods=["nope"])


def test_bench_outputs_on_the_kinematic_robot(tmp_path):
    """A small bench: table, csv, results with start poses and step files, plots, README; metrics from records."""
    bench = parse_bench_config(_bench_dict(trials=2))
    out = run_bench(bench, tmp_path, command="vgmvs bench test.yaml")
    doc = json.loads((tmp_path / "results.json").read_text())
    assert doc["complete"] and len(doc["trials"]) == 12 and len(doc["cells"]) == 6
    trials = {t["id"]: t for t in doc["trials"]}
    for setting in ("small", "large"):
        for i in range(2):
            starts = [np.array(trials[f"kin/{setting}/{m}/{i}"]["start"]["T_w_e"]) for m in ("exact", "noisy")]
            np.testing.assert_allclose(starts[0], starts[1], atol=1e-12)  # same start pose for every method
            exact = trials[f"kin/{setting}/exact/{i}"]
            assert exact["reason"] == "converged" and exact["e_t_mm"] < 0.3 and exact["e_R_deg"] < 0.3
            assert trials[f"kin/{setting}/slow/{i}"]["reason"] == "timeout"
            rows = list(csv.DictReader(open(tmp_path / exact["steps"])))
            assert len(rows) == exact["iterations"]
    for cell in doc["cells"]:
        mine = [t for t in doc["trials"] if (t["setting"], t["method"]) == (cell["setting"], cell["method"])]
        assert strip_timing(cell_metrics(mine)) == strip_timing({k: cell[k] for k in cell_metrics(mine)})
    assert len({t["reference_sha1"] for t in doc["trials"]}) == 1  # one reference image per scene
    slow = next(c for c in doc["cells"] if c["method"] == "slow")
    assert slow["conv_rate"] == 0.0 and slow["e_t_mm"] is None
    table = (tmp_path / "table.md").read_text()
    assert "| Kinematic | Init. pose pert. | Small | Oracle | **100** |" in table
    assert "| Never converges | 0 | -- | -- | -- |" in table
    assert len(list(csv.DictReader(open(tmp_path / "table.csv")))) == 6
    assert out.plots == ["fig3_kin_large.png"] and (tmp_path / "fig3_kin_large.png").stat().st_size > 10_000
    readme = (tmp_path / "README.md").read_text()
    assert "vgmvs bench test.yaml" in readme and "ground truth + noise" in readme and "numpy" in readme


def test_reuse_modes_give_the_same_trials(tmp_path):
    """Keeping the world, keeping only perception or rebuilding all: the same records (kinematic robot)."""
    doc = _bench_dict(trials=2)
    doc["tasks"]["kin"]["methods"] = ["noisy"]
    doc["tasks"]["kin"]["settings"] = ["small"]
    docs = []
    for mode in ("all", "perception", "none"):
        run_bench(parse_bench_config({**doc, "reuse": mode}), tmp_path / mode)
        res = json.loads((tmp_path / mode / "results.json").read_text())
        docs.append(strip_timing(res["trials"]))
    assert docs[0] == docs[1] == docs[2]


def test_record_trial_writes_one_rerun_recording_per_method(tmp_path):
    doc = _bench_dict(trials=1, record_trial=True)
    doc["tasks"]["kin"]["methods"] = ["exact", "noisy"]
    doc["tasks"]["kin"]["settings"] = ["large"]
    run_bench(parse_bench_config(doc), tmp_path)
    trials = json.loads((tmp_path / "results.json").read_text())["trials"]
    recorded = sorted(t["id"] for t in trials if t.get("recording"))
    assert recorded == ["kin/large/exact/0", "kin/large/noisy/0"]  # the plotted cell's trial, every method
    for t in trials:
        if t.get("recording"):
            assert (tmp_path / t["recording"]).stat().st_size > 1000


def test_table_layout_writes_group_names_once():
    bench = parse_bench_config(_bench_dict(trials=1))
    base = {"trials": 1, "conv_rate": 100.0, "e_t_mm": 1.0, "e_R_deg": 1.0, "iterations": 3.0, "success_rate": None,
            "e_t_mm_median": 1.0, "e_t_mm_p90": 1.0, "e_R_deg_median": 1.0, "e_R_deg_p90": 1.0, "reasons": {},
            "timing": {"ms_per_step_mean": 1.0}, "best": {}}
    cells = [{**base, "task": "kin", "setting": s, "method": m, "task_label": "Kinematic", "eval_type": "Init.",
              "setting_label": s.title(), "method_label": m} for s in ("small", "large") for m in ("a", "b")]
    rows = [r for r in table_markdown(bench, cells).splitlines() if r.startswith("| ")][1:5]
    assert rows[0].startswith("| Kinematic | Init. | Small | a |")
    assert rows[1].startswith("|  |  |  | b |")
    assert rows[2].startswith("|  |  | Large | a |")


def _write_yaml(path: Path, doc) -> Path:
    path.write_text(yaml.safe_dump(doc))
    return path


def _processes_with(env_entry: bytes) -> list[int]:
    found = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit() and int(d.name) != os.getpid():
            try:
                if env_entry in (d / "environ").read_bytes().split(b"\0"):
                    found.append(int(d.name))
            except OSError:
                pass
    return found


def _describe(pid: int) -> str:
    """A left-over process, for the failure message: its command line and its State / PPid lines."""
    try:
        cmd = (Path("/proc") / str(pid) / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
        status = (Path("/proc") / str(pid) / "status").read_text().splitlines()
        return f"{pid}: {cmd[:200]} | " + " ".join(ln for ln in status if ln.startswith(("State", "PPid")))
    except OSError as exc:
        return f"{pid}: gone ({exc})"


def test_a_worker_started_after_its_bench_died_exits(tmp_path):
    """A worker whose initializer runs after the bench is gone (its parent is not the pid it was given) ends at
    once instead of waiting for work forever."""
    code = ("import os; from vgmvs.bench.worker import init_worker; "
            "init_worker(1, parent=os.getppid() + 1); print('still running')")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    # os._exit(1) from the initializer: no output and no traceback (an error would also give returncode 1)
    assert proc.returncode == 1 and not proc.stdout and "Traceback" not in proc.stderr, proc.stdout + proc.stderr


def test_killed_bench_resumes_to_the_same_results(tmp_path):
    """Kill the bench (two workers) after 3 trials, tear the log's last line, resume: same results.json."""
    doc = _bench_dict(trials=2)
    doc["tasks"]["kin"]["methods"] = ["exact", "noisy"]
    cfg = _write_yaml(tmp_path / "bench.yaml", doc)

    full = tmp_path / "full"
    run_bench(cfg, full)

    part = tmp_path / "part"
    env = {**os.environ, ABORT_ENV: "3", "VGMVS_BENCH_TEST_MARK": str(tmp_path)}
    with open(tmp_path / "killed.log", "w") as log:
        proc = subprocess.run([sys.executable, "-m", "vgmvs.cli", "bench", str(cfg), "--out", str(part),
                               "--workers", "2", "--no-progress"], env=env, stdout=log, stderr=log, timeout=120)
    assert proc.returncode == 137, (tmp_path / "killed.log").read_text()
    if Path("/proc").is_dir():  # the orphaned workers notice and exit (they would wait for work forever)
        mark = f"VGMVS_BENCH_TEST_MARK={tmp_path}".encode()
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline and _processes_with(mark):
            time.sleep(0.2)
        left = _processes_with(mark)
        assert not left, [_describe(pid) for pid in left]
    lines = (part / LOG_NAME).read_text().splitlines()
    assert len(lines) == 3 and not (part / "results.json").exists()
    with open(part / LOG_NAME, "a") as f:
        f.write('{"id": "kin/large/noisy/1", "reas')  # killed while writing a line

    resumed = run_bench(cfg, part, resume=True)
    assert resumed.ran == 8 - 3
    a = json.loads((full / "results.json").read_text())
    b = json.loads((part / "results.json").read_text())
    assert strip_timing(a) == strip_timing(b)
    main_table = [(d / "table.md").read_text().split("## Spread")[0] for d in (full, part)]  # no wall times
    assert main_table[0] == main_table[1]


def test_resume_grows_and_narrows_and_fresh_run_refuses_a_used_dir(tmp_path):
    doc = _bench_dict(trials=1)
    doc["tasks"]["kin"]["methods"] = ["exact"]
    doc["tasks"]["kin"]["settings"] = ["small"]
    run_bench(parse_bench_config(doc), tmp_path)
    with pytest.raises(ConfigError, match="already holds a bench.*--resume"):
        run_bench(parse_bench_config(doc), tmp_path)
    again = run_bench(parse_bench_config(doc), tmp_path, resume=True)
    assert again.ran == 0 and again.results["complete"]
    grown = run_bench(parse_bench_config(doc), tmp_path, resume=True, trials=2)  # the same config, more trials
    assert grown.ran == 1 and grown.results["complete"] and len(grown.results["trials"]) == 2
    first = [t for t in again.results["trials"] if t["id"].endswith("/0")]
    assert [t for t in grown.results["trials"] if t["id"].endswith("/0")] == first  # kept, not run again
    assert run_bench(parse_bench_config(doc), tmp_path, resume=True, trials=1).ran == 0  # and narrows back
    with pytest.raises(ConfigError, match="no bench to resume"):
        run_bench(parse_bench_config(doc), tmp_path / "empty", resume=True)


def test_resume_after_a_config_edit_reruns_only_the_trials_it_changed(tmp_path, capsys):
    doc = _bench_dict(trials=1)
    doc["tasks"]["kin"]["methods"] = ["exact", "noisy"]
    doc["tasks"]["kin"]["settings"] = ["small"]
    first = run_bench(parse_bench_config(doc), tmp_path)
    assert first.ran == 2
    before = {t["id"]: t for t in first.results["trials"]}
    changed = json.loads(json.dumps(doc))
    changed["methods"]["noisy"]["estimator"]["translation_noise_mm"] = 0.1
    capsys.readouterr()
    again = run_bench(parse_bench_config(changed), tmp_path, resume=True)
    assert "methods.noisy.estimator.translation_noise_mm" in capsys.readouterr().err
    assert again.ran == 1  # the noisy trial, whose run the edit changed
    after = {t["id"]: t for t in again.results["trials"]}
    assert set(after) == set(before)
    exact = next(k for k in after if "/exact/" in k)
    assert after[exact] == before[exact]  # kept, not run again
    assert json.loads((tmp_path / "bench.json").read_text())["config"]["methods"]["noisy"]["estimator"][
        "translation_noise_mm"] == 0.1
    assert run_bench(parse_bench_config(changed), tmp_path, resume=True).ran == 0


def test_a_table_of_an_unfinished_bench_says_it_is_incomplete(tmp_path):
    doc = _bench_dict(trials=1)
    doc["tasks"]["kin"]["methods"] = ["exact", "noisy"]
    doc["tasks"]["kin"]["settings"] = ["small"]
    run_bench(parse_bench_config(doc), tmp_path)
    assert "Incomplete" not in (tmp_path / "table.md").read_text()
    report = run_bench(parse_bench_config(doc), tmp_path, resume=True, trials=2, report_only=True)
    assert report.ran == 0 and not report.results["complete"]
    assert all(c["planned"] == 2 and c["trials"] == 1 for c in report.results["cells"])
    table = (tmp_path / "table.md").read_text()
    assert "**Incomplete: 2 of 4 trials.**" in table and "Kinematic / Small / Oracle (1 of 2)" in table


def test_input_digests_name_the_files_a_run_reads(tmp_path):
    from vgmvs.resources import input_digests

    weights = tmp_path / "model.safetensors"
    weights.write_bytes(b"first weights")
    run = {"estimator": {"type": "x", "checkpoint": str(weights), "note": "not/a/file.json"}, "loop": {"rate_hz": 30}}
    first = input_digests(run)
    assert list(first) == [str(weights)] and len(first[str(weights)]) == 16
    assert input_digests(run) == first
    weights.write_bytes(b"other, longer weights")  # overwritten in place: same path, another digest
    assert input_digests(run)[str(weights)] != first[str(weights)]


def test_resume_reruns_a_trial_whose_input_files_changed(tmp_path, capsys):
    doc = _bench_dict(trials=2)
    doc["tasks"]["kin"]["methods"] = ["exact"]
    doc["tasks"]["kin"]["settings"] = ["small"]
    first = run_bench(parse_bench_config(doc), tmp_path)
    assert first.ran == 2
    log = tmp_path / LOG_NAME
    lines = [json.loads(line) for line in log.read_text().splitlines()]
    assert all(rec["inputs"] == {} for rec in lines)  # the oracle reads no file
    lines[0]["inputs"] = {"models/x/model.safetensors": "0123456789abcdef"}  # as if it had read one since changed
    lines[1].pop("inputs")  # a line from before digests were recorded counts as it did
    log.write_text("".join(json.dumps(rec) + "\n" for rec in lines))
    capsys.readouterr()
    again = run_bench(parse_bench_config(doc), tmp_path, resume=True)
    assert again.ran == 1 and again.results["complete"]
    assert "models/x/model.safetensors" in capsys.readouterr().err


def test_cli_bench_and_shipped_configs(tmp_path, capsys, registry):
    """`vgmvs bench` runs the shipped kinematic config; every shipped bench config parses."""
    from vgmvs.cli import main

    (tmp_path / "pub").mkdir()
    (tmp_path / "pub" / "fig3_kinematic_gone.png").write_bytes(b"a plot of a cell no longer drawn")
    (tmp_path / "pub" / "notes.md").write_text("not the bench's: kept")
    rc = main(["bench", str(ROOT / "configs/bench/kinematic.yaml"), "--trials", "1", "--out", str(tmp_path / "k"),
               "--no-progress", "--publish", str(tmp_path / "pub")])
    assert rc == 0
    out = capsys.readouterr().out
    assert "| Kinematic |" in out and "trials run" in out
    assert {p.name for p in (tmp_path / "pub").iterdir()} == {"table.md", "table.csv", "README.md",
                                                              "fig3_kinematic_large.png", "notes.md"}
    assert main(["bench", str(ROOT / "configs/bench/kinematic.yaml"), "--out", str(tmp_path / "k")]) == 2
    shipped = sorted((ROOT / "configs/bench").glob("*.yaml"))
    assert {p.name for p in shipped} >= {"table1.yaml", "ci.yaml", "kinematic.yaml"}
    for path in shipped:  # every section validates against the registered components' config classes
        bench = load_bench_config(path)
        assert isinstance(bench, BenchConfig) and plan_trials(bench, registry, trials=1, source=str(path))


# ---------------------------------------------------------------- the guard table (docs/loop.md)
def _guard_dict(trials=1, **guard):
    doc = _bench_dict(trials=trials)
    doc["tasks"]["kin"]["methods"] = ["exact", "slow"]
    doc["guard"] = {"loop": {"converge_ticks": 3}, **guard}
    return doc


def test_guard_block_plans_the_same_trials_again_with_the_guard(registry):
    """Same seeds and start settings as the paper's trials, the guard's loop on top, distinct ids and files;
    `guard.methods` restricts it, `guard.overrides` changes one method's guarded trials only."""
    bias = {"exact": {"estimator": {"translation_bias_mm": [0, 0, 1]}}}
    doc = _guard_dict(trials=2, methods=["exact"], overrides=bias)
    plan = plan_trials(parse_bench_config(doc), registry)
    paper = [t for t in plan if not t.guard]
    guarded = {(t.setting, t.method, t.index): t for t in plan if t.guard}
    assert len(paper) == 2 * 2 * 2 and len(guarded) == 2 * 2  # only `exact` is guarded
    for t in paper:
        if t.method != "exact":
            continue
        g = guarded[(t.setting, t.method, t.index)]
        assert g.id == "guard/" + t.id and g.seed == t.seed and g.run["trial"] == t.run["trial"]
        assert g.run["loop"] == {**t.run["loop"], "converge_ticks": 3}
        assert g.run["estimator"] == {**t.run["estimator"], "translation_bias_mm": [0, 0, 1]}
        assert "converge_ticks" not in t.run["loop"] and "translation_bias_mm" not in t.run["estimator"]
        assert g.steps_relpath.startswith("trials_guard/") and t.steps_relpath.startswith("trials/")
        assert not g.record
    # without the block: the plan and its fingerprint are what they were before guards existed
    import hashlib

    from vgmvs.bench.config import fingerprint

    plain = parse_bench_config(_bench_dict(trials=2))
    plain_plan = plan_trials(plain, registry)
    old_doc = {"bench": {k: v for k, v in plain.model_dump(mode="json").items() if k != "guard"},
               "plan": [(t.id, t.run, t.record) for t in plain_plan]}
    old = hashlib.sha256(json.dumps(old_doc, sort_keys=True).encode()).hexdigest()[:16]
    assert fingerprint(plain, plain_plan) == old
    assert not any(t.guard for t in plain_plan)


def test_bad_guard_blocks_fail_clearly(registry):
    with pytest.raises(ConfigError, match="guard.methods: unknown method 'nope'"):
        parse_bench_config(_guard_dict(methods=["nope"]))
    with pytest.raises(ConfigError, match=r"\(guard\).*loop.converge_tick"):
        plan_trials(parse_bench_config(_guard_dict(loop={"converge_tick": 3})), registry)
    with pytest.raises(ConfigError, match=r"\(guard\).*estimator.symmetric: unknown field"):
        plan_trials(parse_bench_config(_guard_dict(overrides={"exact": {"estimator": {"symmetric": True}}})), registry)


def test_guard_table_is_written_beside_table_one_and_resumes(tmp_path):
    """table.md holds the paper's trials only; table_guard.md / .csv the guarded ones (exact oracle: K-1 = 2 more
    ticks each). A bench interrupted among its guarded trials resumes to the same results."""
    doc = _guard_dict(trials=1)
    full = tmp_path / "full"
    out = run_bench(parse_bench_config(doc), full, publish=tmp_path / "pub")
    res = json.loads((full / "results.json").read_text())
    assert res["complete"] and len(res["trials"]) == 8 and len(res["cells"]) == 4 and len(res["guard_cells"]) == 4
    trials = {t["id"]: t for t in res["trials"]}
    for setting in ("small", "large"):
        paper, guarded = trials[f"kin/{setting}/exact/0"], trials[f"guard/kin/{setting}/exact/0"]
        assert paper["converged"] and guarded["converged"]
        assert guarded["iterations"] == paper["iterations"] + 2
        assert guarded["start"] == paper["start"]  # the same start pose
        assert guarded["steps"].startswith("trials_guard/") and (full / guarded["steps"]).is_file()
    cell = next(c for c in res["guard_cells"] if (c["setting"], c["method"]) == ("small", "exact"))
    assert cell["iterations"] == trials["guard/kin/small/exact/0"]["iterations"]
    table, guard_table = (full / "table.md").read_text(), (full / "table_guard.md").read_text()
    assert "# test bench: with the premature-convergence guard" in guard_table and "converge_ticks: 3" in guard_table
    assert "converge_ticks" not in table
    assert len(list(csv.DictReader(open(full / "table_guard.csv")))) == 4
    assert "table_guard.md" in (full / "README.md").read_text()
    assert {"table_guard.md", "table_guard.csv"} <= {p.name for p in (tmp_path / "pub").iterdir()}
    assert out.ran == 8

    part = tmp_path / "part"  # as if killed after 5 trials: guarded and paper trials finished, both kinds left
    part.mkdir()
    (part / "bench.json").write_text((full / "bench.json").read_text())
    lines = (full / LOG_NAME).read_text().splitlines()
    assert sum(line.startswith('{"id": "guard/') for line in lines[:5]) == 2  # run order: (task, method) groups
    (part / LOG_NAME).write_text("\n".join(lines[:5]) + "\n")
    resumed = run_bench(parse_bench_config(doc), part, resume=True)
    assert resumed.ran == 3
    assert strip_timing(json.loads((part / "results.json").read_text())) == strip_timing(res)
    assert (part / "table_guard.md").read_text().split("## Spread")[0] == guard_table.split("## Spread")[0]


def test_dry_run_lists_the_guarded_cells_apart(tmp_path, capsys):
    from vgmvs.cli import main

    cfg = _write_yaml(tmp_path / "bench.yaml", _guard_dict(trials=2, methods=["exact"]))
    assert main(["bench", str(cfg), "--dry-run"]) == 0
    out = capsys.readouterr().out
    assert "exact [guard]" in out and "OK, 12 trials in 6 cells" in out  # 2 settings x (2 methods + 1 guarded)
