"""One torch thread per test process, as in training and evaluation (``swarmtrack train`` and
``evaluate`` set the same): the numbers do not depend on the machine's cores, and the two workers of
``pytest -n 2`` do not each spread over both cores, where eager torch runs many times slower.

How ``pytest -n 2 --dist loadgroup --no-loadscope-reorder`` (the README's test command) shares the tests
between its workers: each file's tests run on one worker, in order, as they share module fixtures, except
the learning tests, minutes of training each, which are one unit apiece; the longest units are queued
first, so that no worker is left running one alone at the end."""

import os

import pytest

for _var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS"):  # subprocesses a test starts inherit these
    os.environ.setdefault(_var, "1")

import torch  # noqa: E402  (after the variables, which torch reads when it loads)

torch.set_num_threads(1)

ONE_UNIT_PER_TEST = "test_learning.py"
# the files that take longest, longest first (about 600, 450 and 90 s of one core: pytest --durations)
LONGEST_FIRST = (ONE_UNIT_PER_TEST, "test_experiments.py", "test_train.py")


def pytest_collection_modifyitems(config, items):
    for item in items:
        name = item.path.name
        item.add_marker(pytest.mark.xdist_group(item.nodeid if name == ONE_UNIT_PER_TEST else name))
    # a stable sort: the tests of one file keep their order
    items.sort(key=lambda item: (LONGEST_FIRST.index(item.path.name) if item.path.name in LONGEST_FIRST
                                 else len(LONGEST_FIRST)))
