"""``trainer.backend=ray`` and ``evaluate.py backend=ray`` on a two-node Ray cluster started on this
machine (``ray.cluster_utils.Cluster``, one CPU per node): the same CSV rows and the same JSON as
``backend=local``, and the actors really on both nodes."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ray = pytest.importorskip("ray")
from ray.cluster_utils import Cluster  # noqa: E402

from b4lc_torch.trainers import ConfigError, make_trainer  # noqa: E402
from b4lc_torch.workers import RayWorkers, make_workers  # noqa: E402
from test_trainers import PSO_TINY, make_cfg, read_rows, strip_timing  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def cluster():
    """A head node and a second node, one CPU each; this test process is not connected yet."""
    c = Cluster(initialize_head=True, head_node_args={"num_cpus": 1})
    c.add_node(num_cpus=1)
    c.wait_for_nodes()
    yield c
    ray.shutdown()
    c.shutdown()


def test_pso_on_the_cluster_logs_the_same_rows(tmp_path, cluster):
    """Two PSO iterations of 4 particles: 2 Ray actors (one per node) vs this process. Eager
    controllers: each new actor process would compile its own (~30 s on one CPU)."""
    rows, nodes = {}, None
    for backend in ("local", "ray"):
        extra = ["trainer.workers=1"] if backend == "local" else [
            "trainer.workers=2", "trainer.backend=ray", f"ray.address={cluster.address}"]
        trainer = make_trainer(make_cfg(tmp_path / backend, *PSO_TINY, "trainer.iterations=2", "compile=false",
                                        *extra))
        assert trainer.settings.backend == backend
        if backend == "ray":
            assert isinstance(trainer.problem.workers, RayWorkers)
            nodes = trainer.problem.workers.nodes()
        trainer.train()
        rows[backend] = strip_timing(read_rows(trainer.logger.path("pso")))
    assert len(set(nodes)) == 2  # one actor on each node
    assert rows["local"] == rows["ray"] and len(rows["local"]) == 2


def test_evaluation_on_the_cluster_writes_the_same_json(tmp_path, cluster):
    """evaluate.py backend=ray (a second driver joining the cluster) vs backend=local, with a
    push: the same per-episode rows, summary and push record."""
    common = ["episodes=3", "steps=2", "time_limit=1.5", "compile=false", "push_force=[100,0,0]",
              "push_time=0.1", "baseline=null"]
    out = {}
    for backend in ("local", "ray"):
        extra = [] if backend == "local" else ["backend=ray", "workers=2", f"ray.address={cluster.address}"]
        path = tmp_path / f"{backend}.json"
        proc = subprocess.run([sys.executable, str(ROOT / "scripts" / "evaluate.py"),
                               f"hydra.run.dir={tmp_path / backend}", *common, *extra, f"output={path}"],
                              cwd=tmp_path, capture_output=True, text=True, timeout=900,
                              env={**os.environ, "HYDRA_FULL_ERROR": "0"})
        assert proc.returncode == 0, proc.stderr[-2000:]
        out[backend] = json.loads(path.read_text())
    assert out["local"] == out["ray"]
    assert [e["seed"] for e in out["ray"]["episodes"]] == [0, 1, 2] and out["ray"]["push"]["pushed"] >= 0


def test_bad_backend_settings_are_one_line_errors(tmp_path, cluster):
    with pytest.raises(ConfigError, match=r"trainer\.backend: must be one of \['local', 'ray'\], got 'spark'"):
        make_trainer(make_cfg(tmp_path / "a", *PSO_TINY, "trainer.backend=spark"))
    with pytest.raises(ConfigError, match=r"ray\.address: must be null"):
        make_trainer(make_cfg(tmp_path / "b", *PSO_TINY, "ray.address=''"))
    with pytest.raises(ValueError, match=r"trainer\.workers=3: the Ray cluster has 2 CPUs"):
        make_workers(dict, 3, "ray", cluster.address, setting="trainer.workers")
