"""The Ray backend gives the same rows as the in-process runner (one local Ray instance, 2 CPUs)."""

from __future__ import annotations

import json
import os

import pytest

from turni_lab.experiments.runner import example_task, run_tasks

pytestmark = pytest.mark.ray
ray = pytest.importorskip("ray")

TASKS = [{"x": float(i), "seeds": 2} for i in range(4)]


@pytest.fixture(scope="module")
def local_ray(tmp_path_factory):
    os.environ["RAY_AUTH_MODE"] = "disabled"
    temp = tmp_path_factory.mktemp("ray")
    ray.init(num_cpus=2, include_dashboard=False, _temp_dir=str(temp), log_to_driver=False)
    yield
    ray.shutdown()


def test_ray_matches_inline(local_ray, tmp_path):
    inline = run_tasks(example_task, TASKS, tmp_path / "a", backend="inline", progress=False)
    on_ray = run_tasks(example_task, TASKS, tmp_path / "b", backend="ray", progress=False)
    assert on_ray == inline
    assert ray.is_initialized()  # the runner leaves an instance it did not start running


def test_ray_resumes(local_ray, tmp_path):
    run_tasks(example_task, TASKS[:2], tmp_path, backend="ray", progress=False)
    rows = run_tasks(example_task, TASKS, tmp_path, backend="ray", progress=False)
    assert len(rows) == 8
    assert len((tmp_path / "results.jsonl").read_text().splitlines()) == 8


def test_ray_sweep_rows_match_inline(local_ray, tmp_path):
    from turni_lab.experiments.sweeps import grid, run_config

    tasks = grid(
        "parity", {"n": [2], "learner": ["backprop", "backmodel-fullbp"], "seeds": [2], "cap": [400]}
    )
    inline = run_tasks(run_config, tasks, tmp_path / "a", backend="inline", progress=False)
    on_ray = run_tasks(run_config, tasks, tmp_path / "b", backend="ray", progress=False)
    assert json.dumps(on_ray) == json.dumps(inline)  # (NaN errors of sets that parity does not have)
