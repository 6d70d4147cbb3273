"""ROS 2 node of the scripted participant: hears prompts, feels MSDV, answers via misc/submit.

For demos and end-to-end tests without a person: it subscribes ``msdv/state`` (the running
MSDV_total) and ``misc/prompt``, and sends the :class:`~misc_logger_node.scripted.
ScriptedParticipant`'s ratings to the logger's ``misc/submit`` service.
"""

import math
import sys

from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.node import Node

from misc_logger_node.scripted import PROFILES, ScriptedParticipant, SusceptibilityProfile
from misc_logger_node.session import ConfigError
from road2track_core import Param
from road2track_interfaces.msg import MiscPrompt, MiscRating, MsdvState
from road2track_interfaces.srv import SubmitMisc
from road2track_ros import check_ranges, declare_all, names, qos
from road2track_ros.clock import node_clock
from road2track_ros.node_main import run_node

PARAMS = [
    Param('participant.profile', 'medium', f'Susceptibility profile: one of {sorted(PROFILES)}.',
          read_only=True),
    Param('participant.seed', 0, 'Seed of the missed-prompt draws.', read_only=True,
          min_value=0, max_value=2**31 - 1),
    Param('participant.answer_delay_s', -1.0, 'Time from the beep to the answer [s]; '
          '-1 = the profile\'s.', read_only=True, min_value=-1.0, max_value=60.0),
    Param('participant.miss_probability', -1.0, 'Chance of missing a prompt (0-1); -1 = the '
          'profile\'s.', read_only=True, min_value=-1.0, max_value=1.0),
    Param('participant.keypad', False, 'Answer with SOURCE_KEYPAD (as if on the CAN keypad) '
          'instead of SOURCE_SERVICE.', read_only=True),
]


class ScriptedParticipantNode(Node):
    """A scripted participant on the ROS graph."""

    def __init__(self) -> None:
        super().__init__('scripted_participant')
        self._params = {p.name: p for p in PARAMS}
        try:
            v = declare_all(self, PARAMS)
        except (InvalidParameterTypeException, InvalidParameterValueException) as e:
            raise ConfigError(str(e)) from e
        self.add_on_set_parameters_callback(lambda ch: check_ranges(self._params, ch))
        name = v['participant.profile']
        if name not in PROFILES:
            raise ConfigError(f'participant.profile: expected one of {sorted(PROFILES)}, '
                              f'got {name!r}')
        base = PROFILES[name]
        fields = {f: getattr(base, f) for f in base.__dataclass_fields__}
        if v['participant.answer_delay_s'] >= 0:
            fields['answer_delay_s'] = v['participant.answer_delay_s']
        if v['participant.miss_probability'] >= 0:
            fields['miss_probability'] = v['participant.miss_probability']
        self.participant = ScriptedParticipant(SusceptibilityProfile(**fields),
                                               clock=node_clock(self), seed=v['participant.seed'])
        self._source = (MiscRating.SOURCE_KEYPAD if v['participant.keypad']
                        else MiscRating.SOURCE_SERVICE)
        self._client = self.create_client(SubmitMisc, names.MISC_SUBMIT)
        self._seen_prompts: set[tuple[str, int]] = set()
        self.create_subscription(MsdvState, names.MSDV_STATE, self._on_msdv, qos.STATUS)
        self.create_subscription(MiscPrompt, names.MISC_PROMPT, self._on_prompt, qos.EVENTS)
        self.create_timer(0.1, self._on_timer)
        self.get_logger().info(f'scripted participant, profile {name}')

    def _on_msdv(self, msg: MsdvState) -> None:
        if math.isfinite(msg.msdv_total) and msg.msdv_total >= 0:
            self.participant.observe_msdv(msg.msdv_total)

    def _on_prompt(self, msg: MiscPrompt) -> None:
        key = (msg.session.run_id, msg.minute_index)
        if key in self._seen_prompts:
            return
        self._seen_prompts.add(key)
        if not self.participant.on_prompt(msg.minute_index):
            self.get_logger().info(f'misses prompt {msg.minute_index} (scripted)')

    def _on_timer(self) -> None:
        for value in self.participant.poll():
            if not self._client.service_is_ready():
                self.get_logger().warning(f'MISC {value} not sent: {names.MISC_SUBMIT} is not '
                                          'available')
                continue
            fut = self._client.call_async(SubmitMisc.Request(value=value, source=self._source))
            fut.add_done_callback(lambda f, v=value: self._on_result(v, f))

    def _on_result(self, value: int, fut) -> None:
        res = fut.result()
        if res is None or not res.accepted:
            why = res.message if res is not None else 'no response'
            self.get_logger().warning(f'MISC {value} refused by the logger: {why}')
        else:
            self.get_logger().info(f'said MISC {value}: {res.message}')


def main(args: list[str] | None = None) -> int:
    """Run the scripted participant node."""
    return run_node(ScriptedParticipantNode, args, node_name='scripted_participant')


if __name__ == '__main__':
    sys.exit(main())
