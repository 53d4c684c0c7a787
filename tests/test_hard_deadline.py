"""The last step of a console process cannot hang it (issue 31.8): Fast DDS 2.14 can lock
up for good while it destroys a participant, holding the GIL (seen in CI: a `bridge-sim
wind` given SIGINT while its node was stopped never exited). A ROS session's teardown
therefore runs at the very end, after every output is written, under
``signals.hard_deadline``: a POSIX timer whose C thread prints one line and exits with
the process's status, which no held GIL can stop. Real processes; the lock-up itself is
stood in for by libc's sleep called with the GIL held (ctypes.PyDLL)."""
import subprocess
import sys
import textwrap

HANG_S = 120  # a guard against a hang only: each case ends in about 2 s

STUCK = 'import ctypes\nSTUCK = lambda: ctypes.PyDLL(None).sleep(600)  # the GIL held\n'


def _python(code: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, '-c', STUCK + textwrap.dedent(code)],
                          capture_output=True, text=True, timeout=HANG_S)


def test_the_deadline_fires_while_the_gil_is_held():
    """The block is stuck in C with the GIL held: a Python thread ticking every 50 ms
    stops, and the deadline still prints its line (with '%' as written) and exits 130."""
    out = _python("""
        import threading, time
        from bridge_sim.signals import hard_deadline
        def tick():
            while True:
                print('tick', flush=True)
                time.sleep(0.05)
        threading.Thread(target=tick, daemon=True).start()
        time.sleep(0.2)
        print('armed', flush=True)
        with hard_deadline(1.0, 130, 'stuck at 50% of its teardown', prog='bridge-sim x'):
            STUCK()
        print('not reached', flush=True)
    """)
    assert out.returncode == 130, out
    assert out.stderr.strip().splitlines()[-1] == 'bridge-sim x: stuck at 50% of its teardown'
    assert 'not reached' not in out.stdout
    after = out.stdout.split('armed', 1)[1]
    # at most the tick that was already past the GIL when the block began: the thread
    # would tick about 20 times in the second if the GIL were free
    assert after.count('tick') <= 1, out.stdout


def test_a_deadline_left_in_time_never_fires():
    out = _python("""
        import time
        from bridge_sim.signals import hard_deadline
        with hard_deadline(1.0, 130, 'must not be printed'):
            pass
        time.sleep(2.5)
        print('done')
    """)
    assert (out.returncode, out.stdout, out.stderr) == (0, 'done\n', '')


def test_a_stuck_teardown_at_the_end_keeps_the_status_and_the_output():
    """A console process (signals.install) whose deferred teardown never returns: what it
    printed before (unflushed) is out, the line names the lock-up, and the exit status
    is the one finish() was given (2 here: the deadline keeps it, whatever it is)."""
    out = _python("""
        import sys
        from bridge_sim import signals
        signals.install()
        signals.TEARDOWN_S = 1.0
        assert signals.defer_teardown(STUCK)
        sys.stdout.write('report written')  # no newline, no flush
        sys.exit(signals.finish(2))
    """)
    assert out.returncode == 2, out
    assert out.stdout == 'report written'
    line = out.stderr.strip().splitlines()[-1]
    assert 'DDS did not finish its shutdown within 1 s' in line, out.stderr
    assert 'exiting without it with status 2' in line


def test_a_teardown_outside_a_console_process_runs_at_once():
    """In a test or a library (no signals.install) nothing is deferred: the caller runs
    its teardown itself, at once."""
    out = _python("""
        from bridge_sim import signals
        print(signals.defer_teardown(lambda: None))
    """)
    assert (out.returncode, out.stdout) == (0, 'False\n'), out


def test_a_console_ros_session_defers_only_the_participant(subprocess_env):
    """A RosSession in a console process: at its exit every entity of its nodes is gone
    (no callback can run), the first node and the context live on until finish(), which
    ends them; the exit status is finish()'s. Real rclpy and DDS."""
    out = subprocess.run([sys.executable, '-c', textwrap.dedent("""
        import sys
        from rclpy.node import Node
        from bridge_sim import signals
        from bridge_sim.ros.lifecycle import RosSession
        signals.install()
        with RosSession([]) as ros:
            first = ros.add(Node('first', context=ros.context))
            second = ros.add(Node('second', context=ros.context))
            first.create_timer(0.1, lambda: None)
            first.create_publisher(__import__('std_msgs.msg').msg.Float64, 'x', 10)
        print('entities', len(list(first.publishers)), len(list(first.timers)),
              len(list(first.services)))
        print('after the session', ros.context.ok(), first.get_name() in
              first.get_node_names())
        status = signals.finish(0)
        print('after finish', ros.context.ok())
        sys.exit(status)
    """)], env=subprocess_env, capture_output=True, text=True, timeout=HANG_S)
    assert out.returncode == 0, out.stderr
    assert out.stdout.splitlines() == ['entities 0 0 0', 'after the session True True',
                                       'after finish False'], out
