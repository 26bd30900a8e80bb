"""The error base classes: what each carries and says."""
from pathlib import Path

import pytest

from fastslam_util.errors import ConfigError, FileError, InvalidInputError


def test_rejected_input_is_a_value_error_with_a_reason():
    error = InvalidInputError('covariance_not_symmetric', 'ids [3]')
    assert isinstance(error, ValueError)
    assert error.reason == 'covariance_not_symmetric'
    assert str(error) == 'covariance_not_symmetric: ids [3]'


def test_a_configuration_error_names_the_field():
    error = ConfigError('num_particles', 'must be >= 1, got 0')
    assert isinstance(error, ValueError) and error.field == 'num_particles'
    assert str(error) == 'num_particles: must be >= 1, got 0'


@pytest.mark.parametrize('line, text', [(None, 'runs/a: metadata.yaml: missing'),
                                        (12, 'runs/a:12: metadata.yaml: missing')])
def test_a_file_error_names_the_file_and_the_line(line, text):
    error = FileError('runs/a', 'metadata.yaml: missing', line)
    assert (error.path, error.reason, error.line) == (Path('runs/a'), 'metadata.yaml: missing', line)
    assert str(error) == text
    with pytest.raises(FileError):
        raise error
