"""The suite's one message shortener, :func:`road2track_core.text.shorten`."""

from road2track_core.can import codec
from road2track_core.text import file_value, shorten


def test_a_short_value_is_shown_whole():
    assert shorten('abc') == 'abc' and shorten('abc', quote=True) == "'abc'"
    assert shorten(b'\xff\xfe') == "b'\\xff\\xfe'" and shorten(None) == 'None'
    assert shorten(2.5) == '2.5' and shorten(True) == 'True'


def test_a_long_value_is_cut_with_its_length():
    assert shorten('y' * 1000, 20) == 'y' * 20 + '... (1000 characters)'
    assert shorten('y' * 1000, 5, quote=True) == "'yyyyy'... (1000 characters)"
    assert shorten(10 ** 30, 4) == '1000... (31 characters)'


def test_a_container_or_an_object_is_described_not_printed():
    assert shorten({'a': 1}) == 'a dict of 1 item(s)'
    assert shorten(list(range(10 ** 6))) == 'a list of 1000000 item(s)'
    assert shorten(object()) == 'object'


def test_a_files_value_is_named_one_way_by_the_dbc_layer_and_the_mapping():
    assert file_value('x' * 100) == shorten('x' * 100, 60, quote=True)
    assert file_value(['a', 'b']) == 'a list of 2 item(s)'
    assert codec.file_value is file_value   # and can_bridge_node.mapping's (its own test)
