"""Worker pools: what each worker process starts with."""

import os

from find_gcp.workers import ONE_THREAD, quiet_worker, run_in_pool

# as this test process was started: a BLAS thread count the user set is theirs to keep
USER_SET = {name: os.environ.get(name) for name in ONE_THREAD}


def test_workers_run_numpys_blas_on_one_thread_and_the_caller_keeps_its_environment():
    before = dict(os.environ)
    seen = {}
    # os.getenv runs in the worker and reads the worker's own environment
    run_in_pool([(name,) for name in ONE_THREAD] * 2, os.getenv, 2, quiet_worker, (),
                lambda value, item: seen.setdefault(item[0], set()).add(value))
    assert seen == {name: {USER_SET[name] or "1"} for name in ONE_THREAD}
    assert dict(os.environ) == before
