"""FASTSLAM_TEST_DOMAINS: the range of ROS domain ids the tests draw from (conftest.py)."""
import pytest

from conftest import DEFAULT_DOMAIN_RANGE, domain_range


@pytest.mark.parametrize('text,expected', [
    (None, DEFAULT_DOMAIN_RANGE), ('', DEFAULT_DOMAIN_RANGE), ('121-200', (121, 200)),
    (' 20-120 ', (20, 120)), ('7-7', (7, 7)), ('0-232', (0, 232))])
def test_a_valid_range_is_read(text, expected):
    assert domain_range(text) == expected


@pytest.mark.parametrize('text', ['abc', '121', '121-', '-5-10', '200-121', '100-233', '1.5-9'])
def test_an_invalid_range_is_an_error_naming_the_variable(text):
    with pytest.raises(ValueError, match='FASTSLAM_TEST_DOMAINS'):
        domain_range(text)
