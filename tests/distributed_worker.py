"""One process of a two-process brdffit batch (tests/test_distributed.py): jax.distributed over CPU
collectives, then fit_many on the same problems in every process; the results go to a JSON file."""

import json
import sys

import jax

port, process_id, n_processes, out = int(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3]), sys.argv[4]
jax.distributed.initialize(coordinator_address=f"localhost:{port}", num_processes=n_processes, process_id=process_id,
                           initialization_timeout=120)

import brdffit  # noqa: E402  (after initialize, as a cluster job would)
from brdffit._data._synth import synthesize  # noqa: E402

problems = [synthesize("mgo", pattern="hemisphere", samples=120, seed=s, params={"c3": 0.1 + 0.05 * s})
            for s in range(8)]
results = brdffit.fit_many(problems, "lambert+trowbridge-reitz+v-groove", chunk_size=8)
with open(out, "w") as f:
    json.dump({"devices": jax.device_count(), "local": jax.local_device_count(),
               "params": [r.params for r in results], "converged": [r.converged for r in results]}, f)
