"""The minute beep: a sound through the machine's audio where it can play one, else the bell.

:class:`Beeper` plays a WAV file (a generated 880 Hz tone, or one given by the user) with the
first player found (``paplay``, ``pw-play``, ``aplay``, ``afplay``) or a user command, without
waiting for it. If no player exists, or the last one failed (no sound server, no device), it
falls back to the terminal bell and says so once.
"""

from collections.abc import Callable
import math
import os
from pathlib import Path
import shlex
import shutil
import struct
import subprocess
import tempfile
import wave

from misc_logger_node.errors import BeepError

#: Players tried in this order; ``{wav}`` is replaced by the file.
PLAYERS = (
    ('paplay', ['paplay', '{wav}']),
    ('pw-play', ['pw-play', '{wav}']),
    ('aplay', ['aplay', '-q', '{wav}']),
    ('afplay', ['afplay', '{wav}']),
)
MODES = ('auto', 'sound', 'bell', 'none')


def make_beep_wav(path: str | os.PathLike, freq_hz: float = 880.0, duration_s: float = 0.35,
                  rate_hz: int = 16000, volume: float = 0.6) -> Path:
    """Write a mono 16-bit WAV of a sine tone with 10 ms fade in and out; return its path."""
    n = int(duration_s * rate_hz)
    fade = max(1, int(0.01 * rate_hz))
    frames = bytearray()
    for i in range(n):
        env = min(1.0, i / fade, (n - 1 - i) / fade)
        frames += struct.pack('<h', int(32767 * volume * env *
                                        math.sin(2 * math.pi * freq_hz * i / rate_hz)))
    path = Path(path)
    with wave.open(str(path), 'wb') as w:
        w.setnchannels(1)
        w.setsampwidth(2)
        w.setframerate(rate_hz)
        w.writeframes(bytes(frames))
    return path


class Beeper:
    """Plays the beep.

    :param mode: ``auto`` (sound if a player exists, else bell), ``sound`` (a player must
        exist), ``bell`` (terminal bell only) or ``none``.
    :param bell: writes the terminal bell (e.g. to the UI's terminal).
    :param command: a player command line with ``{wav}`` (e.g. ``paplay --device=cabin {wav}``);
        empty = the first of :data:`PLAYERS` found.
    :param wav: the sound file; empty = a generated 880 Hz tone.
    :param on_message: called with a line worth logging (fallbacks, failures).
    :raises BeepError: bad mode, missing WAV, or ``sound`` without any player.
    """

    def __init__(self, mode: str = 'auto', bell: Callable[[], None] | None = None,
                 command: str = '', wav: str = '',
                 on_message: Callable[[str], None] | None = None) -> None:
        if mode not in MODES:
            raise BeepError(f'beep.mode: expected one of {list(MODES)}, got {mode!r}')
        self.mode = mode
        self.bell = bell or (lambda: None)
        self.on_message = on_message or (lambda text: None)
        self._proc: subprocess.Popen | None = None
        self._tmpdir: tempfile.TemporaryDirectory | None = None
        self.argv: list[str] | None = None
        if mode in ('auto', 'sound'):
            if wav:
                if not Path(wav).is_file():
                    raise BeepError(f'beep.wav: no such file {wav!r}')
                wav_path = str(wav)
            else:
                self._tmpdir = tempfile.TemporaryDirectory(prefix='misc-beep-')
                wav_path = str(make_beep_wav(Path(self._tmpdir.name) / 'beep.wav'))
            if command:
                argv = shlex.split(command)
                if not argv or shutil.which(argv[0]) is None:
                    raise BeepError(f'beep.command: {argv[0] if argv else command!r} not found')
                self.argv = [a.replace('{wav}', wav_path) for a in argv]
                if '{wav}' not in command:
                    self.argv.append(wav_path)
            else:
                for name, argv in PLAYERS:
                    if shutil.which(name):
                        self.argv = [a.replace('{wav}', wav_path) for a in argv]
                        break
            if self.argv is None:
                if mode == 'sound':
                    raise BeepError('beep.mode sound: no audio player found (tried '
                                    f'{", ".join(n for n, _ in PLAYERS)}); use auto or bell')
                self.on_message('no audio player found: the beep is the terminal bell')

    @property
    def uses_sound(self) -> bool:
        """True while beeps go to an audio player."""
        return self.argv is not None

    def beep(self) -> str:
        """Beep now (never blocks); return what was done: ``sound``, ``bell`` or ``none``."""
        if self.mode == 'none':
            return 'none'
        if self.argv is not None:
            self._check_previous()
        if self.argv is not None:
            try:
                self._proc = subprocess.Popen(self.argv, stdin=subprocess.DEVNULL,
                                              stdout=subprocess.DEVNULL,
                                              stderr=subprocess.DEVNULL)
                return 'sound'
            except OSError as e:
                self._fall_back(f'audio player {self.argv[0]} failed ({e})')
        self.bell()
        return 'bell'

    def poll(self) -> str | None:
        """Check the last beep's player; if it failed, ring the bell now and fall back.

        Call this a few times a second, so a beep the audio could not play (no sound server,
        no device) is replaced by the bell within a fraction of a second, not lost.

        :returns: ``'bell'`` if the bell replaced a failed beep, else ``None``.
        """
        if self.argv is not None and self._check_previous():
            self.bell()
            return 'bell'
        return None

    def _check_previous(self) -> bool:
        """Reap the last player; return True if it failed (and fall back to the bell)."""
        p = self._proc
        if p is None:
            return False
        rc = p.poll()
        if rc is None:
            return False    # still playing: let it
        self._proc = None
        if rc != 0:
            self._fall_back(f'audio player {self.argv[0]} exited with status {rc}')
            return True
        return False

    def _fall_back(self, why: str) -> None:
        self.argv = None
        if self.mode == 'sound':
            self.on_message(f'{why}: beeps now use the terminal bell')
        else:
            self.on_message(f'{why}: the beep is the terminal bell from now on')

    def close(self) -> None:
        """Wait briefly for a playing beep and remove the generated WAV (safe twice)."""
        if self._proc is not None:
            try:
                self._proc.wait(timeout=1.0)
            except subprocess.TimeoutExpired:
                self._proc.kill()
                self._proc.wait()
            self._proc = None
        if self._tmpdir is not None:
            self._tmpdir.cleanup()
            self._tmpdir = None
