"""
Test hygiene (issue 19): no test waits for another process with a bare `time.sleep`.

The rule, over every Python file of tests/ (read with ast): a call to `time.sleep` (or to
`sleep` imported from time) is allowed only

1. as the pause of a poll: inside a `while` loop whose condition or body reads a clock
   (`time.monotonic`, `time.time`, `time.perf_counter`) or a name containing `deadline`,
   and not followed in its block by a `return`, `break` or `raise` (a sleep just before
   leaving the loop is a fixed wait after the condition held, not a pause between polls);
2. as the pacing of the test's own stimulus: inside a `for` loop (one pause per item sent),
   under the same condition of not being followed by a `return`/`break`/`raise`;
3. with an allow-list comment on its line, `# sleep-ok: <reason>` (a non-empty reason): e.g.
   a sleep that is the stimulus itself (a stall of the test's own publisher).

Anything else (a sleep at function level, before a stop, "to let discovery settle") is a
fixed-time wait for another process: wait on a condition with a bounded timeout instead.
"""

import ast
from pathlib import Path

TESTS = Path(__file__).resolve().parent
CLOCKS = {'monotonic', 'time', 'perf_counter', 'monotonic_ns', 'time_ns', 'perf_counter_ns'}
ALLOW = '# sleep-ok:'


def _is_sleep(call, sleep_names) -> bool:
    f = call.func
    if isinstance(f, ast.Attribute):
        return f.attr == 'sleep' and isinstance(f.value, ast.Name) and f.value.id == 'time'
    return isinstance(f, ast.Name) and f.id in sleep_names


def _reads_a_clock(node) -> bool:
    for sub in ast.walk(node):
        if isinstance(sub, ast.Attribute) and sub.attr in CLOCKS and \
                isinstance(sub.value, ast.Name) and sub.value.id == 'time':
            return True
        if isinstance(sub, ast.Name) and 'deadline' in sub.id.lower():
            return True
    return False


def _leaves_after(block, index) -> bool:
    """
    Return whether a return/break/raise follows block[index] in the same block.

    A return/break/raise among the statements after block[index] (same block).
    """
    return any(isinstance(s, (ast.Return, ast.Break, ast.Raise)) for s in block[index + 1:])


def bare_sleeps(source: str, filename='<test>'):
    """[(line, why)] of the sleeps that break the rule in `source`."""
    tree = ast.parse(source, filename)
    lines = source.splitlines()
    sleep_names = {a.asname or a.name for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)
                   and n.module == 'time' for a in n.names if a.name == 'sleep'}
    found = []

    def visit(node, loops):
        """loops: the loops enclosing `node`'s statements, innermost last."""
        for field, value in ast.iter_fields(node):
            if isinstance(value, list) and value and isinstance(value[0], ast.stmt):
                here = loops + [node] if isinstance(node, (ast.While, ast.For)) and \
                    field == 'body' else loops
                for i, stmt in enumerate(value):
                    check(stmt, value, i, here)
                    new_scope = isinstance(stmt, (ast.FunctionDef, ast.AsyncFunctionDef,
                                                  ast.ClassDef))
                    visit(stmt, [] if new_scope else here)
            elif isinstance(value, ast.AST):
                visit(value, loops)

    def check(stmt, block, index, loops):
        if not (isinstance(stmt, ast.Expr) and isinstance(stmt.value, ast.Call)
                and _is_sleep(stmt.value, sleep_names)):
            return
        line = lines[stmt.lineno - 1]
        if ALLOW in line and line.split(ALLOW, 1)[1].strip():
            return
        if not loops:
            found.append((stmt.lineno, 'a fixed wait outside any loop'))
        elif _leaves_after(block, index):
            found.append((stmt.lineno, 'a fixed wait just before leaving the loop'))
        elif isinstance(loops[-1], ast.While) and not _reads_a_clock(loops[-1]):
            found.append((stmt.lineno, 'a poll without a deadline'))

    visit(tree, [])
    return found


def test_no_bare_sleep_in_tests():
    found = []
    for path in sorted(TESTS.glob('*.py')):
        for line, why in bare_sleeps(path.read_text(), str(path)):
            found.append(f'tests/{path.name}:{line}: {why}')
    assert not found, ('bare time.sleep used as a wait (wait on a condition with a deadline, '
                       'or mark a legitimate one "# sleep-ok: <reason>"):\n' + '\n'.join(found))


def test_the_rule_on_examples():
    ok = '''
import time
from time import sleep as nap
def poll(ready):
    deadline = time.monotonic() + 5.0
    while not ready():
        assert time.monotonic() < deadline
        time.sleep(0.05)
def pace(pub, msgs):
    for m in msgs:
        pub.publish(m)
        nap(0.004)
def stall():
    time.sleep(0.5)   # sleep-ok: the stall of our own stream is the stimulus
'''
    assert bare_sleeps(ok) == []
    bad = '''
import time
from time import sleep
def settle(proc):
    time.sleep(1.0)
def after_match(pubs):
    deadline = time.monotonic() + 5.0
    while time.monotonic() < deadline:
        if pubs:
            time.sleep(0.2)
            return
        time.sleep(0.05)
def spin_forever(ready):
    while not ready():
        sleep(0.1)
def unexplained():
    time.sleep(0.3)   # sleep-ok:
'''
    assert [line for line, _ in bare_sleeps(bad)] == [5, 10, 15, 17]
