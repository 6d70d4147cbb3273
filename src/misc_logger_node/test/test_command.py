"""``road2track misc summary``: series and summary from event logs, crash recovery."""

import json

import pytest

from misc_logger_node.output import RunRecorder
from misc_logger_node.session import FakeClock, LoggerSettings, MiscSession, SessionMeta

cli = pytest.importorskip('road2track.cli')


def make_run(folder, run_id, answers, end_with=None):
    rec = RunRecorder(folder, LoggerSettings())
    rec.bind(SessionMeta('P11', 'on-road', 2, 600.0, run_id=run_id))
    clock = FakeClock()
    s = MiscSession(rec.meta, LoggerSettings(), clock, sinks=[rec])
    s.start()
    for k, v in answers:
        while s.run_time() < 60.0 * k + 2.0:
            clock.advance(1.0)
            s.tick()
        s.submit(v, 'keypad')
    if end_with == 'stop':
        s.stop()
    rec.close()
    return folder / f'{run_id}_events.jsonl'


def test_summary_of_a_crashed_run_and_write_its_files(tmp_path, capsys):
    log = make_run(tmp_path, 'crashed', [(0, 0), (1, 1), (3, 2)])
    assert cli.main(['misc', 'summary', str(log), '--series']) == 0
    out = capsys.readouterr().out
    assert 'crashed: P11 on-road session 2: incomplete (shutdown)' in out
    assert 'MISC_max 2 at 182 s' in out and '3/4 prompts answered' in out
    assert '0 1 1 2 2 2 2 2 2 2 2' in out
    assert cli.main(['misc', 'summary', str(tmp_path), '--write']) == 0
    doc = json.loads((tmp_path / 'crashed_summary.json').read_text())
    assert doc['rebuilt_from'] == 'crashed_events.jsonl'
    assert doc['summary']['outcome'] == 'incomplete'
    assert (tmp_path / 'crashed_misc.csv').read_text().count('\n') == 12
    # a second --write never overwrites
    assert cli.main(['misc', 'summary', str(log), '--write']) == 0
    assert 'exist already' in capsys.readouterr().err


def test_summary_json_of_a_stopped_run(tmp_path, capsys):
    make_run(tmp_path, 'stopped', [(0, 1), (1, 4)], end_with='stop')
    assert cli.main(['misc', 'summary', str(tmp_path), '--json']) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc['summary']['outcome'] == 'terminated' and doc['summary']['misc_max'] == 4
    assert [m['misc'] for m in doc['series']] == [1, 4] + [4] * 9
    assert doc['series'][2]['source'] == 'filled'


def test_summary_of_bad_input(tmp_path, capsys):
    assert cli.main(['misc', 'summary', str(tmp_path / 'nope.jsonl')]) == 2
    assert 'no such file' in capsys.readouterr().err
    bad = tmp_path / 'x_events.jsonl'
    bad.write_text('{"kind": "notice"}\n')
    assert cli.main(['misc', 'summary', str(bad)]) == 1
    assert 'expected an event log with a start event' in capsys.readouterr().err


def test_summary_csv_study_table(tmp_path, capsys):
    make_run(tmp_path, 'run-a', [(0, 1), (1, 4)], end_with='stop')
    make_run(tmp_path, 'run-b', [(0, 0)])
    out = tmp_path / 'study.csv'
    assert cli.main(['misc', 'summary', str(tmp_path), '--csv', str(out)]) == 0
    import csv
    rows = list(csv.DictReader(open(out)))
    assert [(r['run_id'], r['misc_max'], r['outcome']) for r in rows] == [
        ('run-a', '4', 'terminated'), ('run-b', '0', 'incomplete')]
    assert rows[0]['participant_id'] == 'P11' and rows[0]['session_number'] == '2'
    assert cli.main(['misc', 'summary', str(tmp_path), '--csv', str(out)]) == 2
    assert 'exists' in capsys.readouterr().err


@pytest.mark.parametrize('which', ['prompt', 'rating', 'every'])
def test_duplicated_event_lines_are_counted_once(tmp_path, capsys, which):
    """A copy tool or a resumed transfer repeats lines: the summary is the same as without."""
    (tmp_path / 'a').mkdir()
    clean = make_run(tmp_path / 'a', 'dup', [(0, 0), (1, 1), (3, 2)])
    assert cli.main(['misc', 'summary', str(clean), '--json']) == 0
    want = json.loads(capsys.readouterr().out)['summary']
    lines = clean.read_text().splitlines(keepends=True)
    kinds = [json.loads(x)['kind'] for x in lines]
    doubled = [x for x, k in zip(lines, kinds, strict=True)
               for _ in range(2 if which in (k, 'every') else 1)]
    (tmp_path / 'b').mkdir()
    dup = tmp_path / 'b' / clean.name
    dup.write_text(''.join(doubled))
    assert cli.main(['misc', 'summary', str(dup), '--json']) == 0
    captured = capsys.readouterr()
    assert json.loads(captured.out)['summary'] == want
    assert want['n_prompts_answered'] == 3 and want['n_ratings'] == 3
    n = len(doubled) - len(lines)
    assert f'{n} duplicated event line' in captured.err and str(dup) in captured.err
