"""IdleWorker: one thread, one job at a time, errors reported, close waits for the job."""

import threading

from goal_ros.worker import IdleWorker


def test_jobs_run_on_one_thread_one_at_a_time_and_errors_do_not_stop_it():
    errors, threads = [], []
    gate = threading.Event()
    w = IdleWorker('probe', errors.append)
    assert not w.busy
    assert w.submit(lambda: (threads.append(threading.current_thread()), gate.wait(5)))
    assert w.busy
    assert not w.submit(lambda: threads.append('refused'))     # one runs: refused
    gate.set()
    assert w.wait_idle(5)

    def boom():
        threads.append(threading.current_thread())
        raise RuntimeError('bad pass')
    assert w.submit(boom) and w.wait_idle(5)
    assert w.submit(lambda: threads.append(threading.current_thread())) and w.wait_idle(5)
    assert len(threads) == 3 and len(set(threads)) == 1          # the same thread each time
    assert threads[0] is not threading.current_thread() and threads[0].name == 'probe'
    assert [str(e) for e in errors] == ['bad pass'] and w.jobs_run == 3
    w.close()
    assert not threads[0].is_alive()
    assert not w.submit(lambda: None)                            # closed: refused


def test_close_lets_the_running_job_finish():
    done = []
    started = threading.Event()
    w = IdleWorker('probe', lambda exc: None)

    def slow():
        started.set()
        threading.Event().wait(0.2)
        done.append(True)
    w.submit(slow)
    assert started.wait(5)
    w.close()
    assert done == [True]


def test_no_thread_starts_before_the_first_job_and_close_without_one_returns():
    w = IdleWorker('probe-idle', lambda exc: None)
    assert not any(t.name == 'probe-idle' for t in threading.enumerate())
    w.close()
    assert not w.busy and not w.submit(lambda: None) and w.jobs_run == 0
    assert not any(t.name == 'probe-idle' for t in threading.enumerate())
