"""One torch thread per test process, as in training and evaluation (``swarmtrack train`` and
``evaluate`` set the same): the numbers do not depend on the machine's cores, and the two workers of
``pytest -n 2`` do not each spread over both cores, where eager torch runs many times slower."""

import os

for _var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS"):  # subprocesses a test starts inherit these
    os.environ.setdefault(_var, "1")

import torch  # noqa: E402  (after the variables, which torch reads when it loads)

torch.set_num_threads(1)
