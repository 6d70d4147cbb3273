import pytest

from experimenter_relay_node.policy import (
    FORBIDDEN,
    RELAYED,
    RelayConfigError,
    RelaySettings,
    check_misc_input,
)


def test_nothing_that_commands_the_vehicle_is_relayable():
    assert not {t for t, _, _ in RELAYED} & FORBIDDEN
    assert all('Plan' not in ty and 'CanFrame' not in ty for _, ty, _ in RELAYED)


@pytest.mark.parametrize('topic', sorted(FORBIDDEN))
def test_forbidden_topic_is_a_config_error(topic):
    with pytest.raises(RelayConfigError, match='never relayed'):
        RelaySettings(1, 2, topics=(topic,))


def test_same_domain_is_refused():
    with pytest.raises(RelayConfigError, match='must differ'):
        RelaySettings(5, 5)


def test_unknown_topic_and_bad_domain():
    with pytest.raises(RelayConfigError, match='not relayable'):
        RelaySettings(1, 2, topics=('vehicle/state_typo',))
    with pytest.raises(RelayConfigError, match=r'^experimenter_domain_id \(parameter '
                                               r'experimenter\.domain_id\): expected <= 101, '
                                               r'got 230 \(range 0 to 101\)$'):
        RelaySettings(1, 230)
    with pytest.raises(RelayConfigError, match=r"experimenter_domain_id .*expected int, got '4'"):
        RelaySettings(1, '4')
    with pytest.raises(RelayConfigError, match=r'^vehicle_domain_id \(ROS_DOMAIN_ID\): '
                                               r'expected a domain id in 0..101, got -1$'):
        RelaySettings(-1, 2)


@pytest.mark.parametrize('value', [-1, 11, 255, 3.0, True, '4', None])
def test_misc_input_range(value):
    with pytest.raises(ValueError, match='0..10'):
        check_misc_input(value)


def test_misc_input_accepts_levels():
    assert [check_misc_input(v) for v in range(11)] == list(range(11))
