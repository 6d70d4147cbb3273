"""The bad-input sweep (``test/sweep_bad_input.py``): its classifier, and a quick subset.

The whole sweep is a script (about 4 minutes); this runs its classifier on cases whose
outcome is known and the issue-26 §4 and §7 cases of ``--quick``, which must be clean.
"""

import importlib.util
from pathlib import Path
import sys

import pytest

_spec = importlib.util.spec_from_file_location(
    'sweep_bad_input', Path(__file__).with_name('sweep_bad_input.py'))
sweep = importlib.util.module_from_spec(_spec)
sys.modules['sweep_bad_input'] = sweep
_spec.loader.exec_module(sweep)


def case(argv, names=('x.csv',), **kw):
    return sweep.Case('canary', 'canary', tuple(argv), tuple(names), **kw)


@pytest.mark.parametrize('argv, status, why', [
    (['python', '-c', 'raise ValueError("x.csv")'], 'failed', 'traceback'),
    (['python', '-c', 'pass'], 'failed', 'exit 0 on bad input'),
    (['python', '-c', 'import time; time.sleep(30)'], 'failed', 'hang'),
    (['python', '-c', 'import os, signal; os.kill(os.getpid(), signal.SIGKILL)'], 'failed',
     'killed by signal 9'),
    (['python', '-c', 'import sys; sys.exit("road2track x: bad input")'], 'vague',
     "does not name ['x.csv']"),
    (['python', '-c', 'import sys; sys.exit(2)'], 'vague', 'without an error message'),
    (['python', '-c', 'import sys; print("road2track x: x.csv: bad", file=sys.stderr); '
      'sys.exit(1)'], 'vague', 'exit 1, expected (2,)'),
    (['python', '-c', 'import sys; print("road2track x: x.csv: bad", file=sys.stderr); '
      'sys.exit(2)'], 'clean', ''),
])
def test_the_classifier(tmp_path, argv, status, why):
    r = sweep.run_case(case(argv, timeout=3), sweep.build_data(tmp_path / 'd')
                       if not (tmp_path / 'd').exists() else tmp_path / 'd', 60)
    assert r.status == status and why in r.why


def test_every_case_has_a_class_and_the_quick_set_covers_every_section():
    cases = sweep.cases()
    quick = {c.klass.split()[0] for c in cases if c.quick}
    assert {'§3', '§4', '§5', '§6', '§7', 'first'} <= quick
    assert len(cases) >= 100 and all(c.names or c.check for c in cases)


@pytest.mark.ros
def test_the_quick_issue_26_section_4_and_7_cases_are_clean(tmp_path):
    d = sweep.build_data(tmp_path / 'data')
    mine = [c for c in sweep.cases() if c.quick and c.klass.startswith(('§4', '§7'))]
    results = sweep.sweep(mine, d, jobs=1, timeout=120)
    bad = [f'{r.case.cid}: {r.status}: {r.why} | {r.first_error}' for r in results
           if r.status != 'clean']
    assert not bad, '\n'.join(bad)
    assert len(results) == len(mine) >= 7
