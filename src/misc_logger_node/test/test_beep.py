"""The prompt beep: audio player when there is one, the terminal bell otherwise."""

import time
import wave

import pytest

from misc_logger_node.beep import Beeper, BeepError, make_beep_wav


def test_generated_wav_is_a_short_tone(tmp_path):
    path = make_beep_wav(tmp_path / 'b.wav', duration_s=0.2, rate_hz=8000)
    with wave.open(str(path)) as w:
        assert (w.getnchannels(), w.getsampwidth(), w.getframerate()) == (1, 2, 8000)
        assert w.getnframes() == 1600


def test_player_that_works_keeps_playing_sound():
    bells = []
    b = Beeper('auto', bell=lambda: bells.append(1), command='true {wav}')
    assert b.uses_sound and b.beep() == 'sound'
    time.sleep(0.2)
    assert b.beep() == 'sound' and not bells
    b.close()


def test_failing_player_falls_back_to_the_bell_and_says_so():
    bells, messages = [], []
    b = Beeper('auto', bell=lambda: bells.append(1), command='false',
               on_message=messages.append)
    assert b.beep() == 'sound'
    b._proc.wait()
    assert b.poll() == 'bell' and bells == [1]        # the failed beep is replaced at once
    assert b.poll() is None
    assert b.beep() == 'bell' and bells == [1, 1]
    assert messages and 'exited with status 1' in messages[0] and 'terminal bell' in messages[0]
    assert b.beep() == 'bell' and len(messages) == 1
    b.close()


def test_no_player_auto_uses_the_bell_sound_mode_refuses(monkeypatch, tmp_path):
    monkeypatch.setenv('PATH', str(tmp_path))
    bells, messages = [], []
    b = Beeper('auto', bell=lambda: bells.append(1), on_message=messages.append)
    assert not b.uses_sound and b.beep() == 'bell' and bells == [1]
    assert 'no audio player found' in messages[0]
    b.close()
    with pytest.raises(BeepError, match='no audio player found'):
        Beeper('sound')


def test_none_mode_and_bad_settings():
    assert Beeper('none').beep() == 'none'
    with pytest.raises(BeepError, match='beep.mode'):
        Beeper('loud')
    with pytest.raises(BeepError, match='no such file'):
        Beeper('auto', wav='/nonexistent.wav')
    with pytest.raises(BeepError, match='not found'):
        Beeper('auto', command='no-such-player-xyz {wav}')
