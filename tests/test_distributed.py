"""Scale-out proven: two processes on this machine joined by jax.distributed (CPU collectives, gloo) fit one
batch split across them, and every process ends with the same results as a single-process fit_many."""

import json
import os
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import brdffit
from brdffit._data._synth import synthesize

pytestmark = pytest.mark.slow
WORKER = Path(__file__).with_name("distributed_worker.py")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("localhost", 0))
        return s.getsockname()[1]


def test_two_processes_fit_one_batch_and_agree_with_one_process(tmp_path):
    port = _free_port()
    env = dict(os.environ, JAX_PLATFORMS="cpu", XLA_FLAGS="--xla_force_host_platform_device_count=1")
    outs = [tmp_path / f"out{i}.json" for i in range(2)]
    procs = [subprocess.Popen([sys.executable, str(WORKER), str(port), str(i), "2", str(outs[i])], env=env,
                              stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True) for i in range(2)]
    logs = [p.communicate(timeout=400)[0] for p in procs]
    assert all(p.returncode == 0 for p in procs), logs
    got = [json.loads(o.read_text()) for o in outs]
    assert [g["devices"] for g in got] == [2, 2] and [g["local"] for g in got] == [1, 1]  # one batch over both
    assert got[0]["params"] == got[1]["params"] and all(got[0]["converged"])
    problems = [synthesize("mgo", pattern="hemisphere", samples=120, seed=s, params={"c3": 0.1 + 0.05 * s})
                for s in range(8)]
    single = brdffit.fit_many(problems, "lambert+trowbridge-reitz+v-groove", chunk_size=8)
    for r, p in zip(single, got[0]["params"]):
        for k, v in r.params.items():
            np.testing.assert_allclose(p[k], v, rtol=1e-9, err_msg=k)
