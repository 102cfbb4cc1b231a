import numpy as np
import pytest

from nimc_toolbox.exceptions import InvalidParameterError, NonFiniteError, ShapeError
from nimc_toolbox.references import parse_reference, sine, square, steps


def test_square_wave_levels_and_timing():
    r = square(0.8, 1.6, 10.0)
    t = np.array([0.0, 0.01, 4.99, 5.01, 9.99, 10.01])
    np.testing.assert_array_equal(r.sample(t)[:, 0], [0.8, 1.6, 1.6, 0.8, 0.8, 1.6])
    assert r.start.tolist() == [0.8]
    two = square([0.0, 1.0], [1.0, 1.5], 4.0).sample([1.0], 2)
    np.testing.assert_array_equal(two, [[1.0, 1.5]])


def test_sine_and_steps_by_hand():
    t = np.linspace(0, 3, 7)
    np.testing.assert_allclose(
        sine(2.0, 0.5, 3.0).sample(t)[:, 0], 2.0 + 0.5 * np.sin(2 * np.pi * t / 3.0)
    )
    s = steps([0.0, 2.0, 5.0], [[1, 2], [3, 4], [5, 6]])
    np.testing.assert_array_equal(
        s.sample([0.0, 2.0, 2.1, 5.5], 2), [[1, 2], [1, 2], [3, 4], [5, 6]]
    )
    np.testing.assert_array_equal(s(5.5), [5, 6])


def test_bad_references_raise():
    with pytest.raises(InvalidParameterError, match="period must be > 0"):
        square(0, 1, 0.0)
    with pytest.raises(InvalidParameterError, match="must increase"):
        steps([0.0, 0.0], [1, 2])
    with pytest.raises(ShapeError, match="one level row per time"):
        steps([0.0, 1.0], [1, 2, 3])
    with pytest.raises(NonFiniteError, match="low must be finite"):
        square(np.nan, 1, 1.0)
    with pytest.raises(InvalidParameterError, match="low must hold real numbers"):
        square("x", 1, 1.0)
    with pytest.raises(ShapeError, match="2 channels for 3 plant outputs"):
        square([0, 1], [1, 2], 1.0).sample([0.0], 3)


def test_parse_reference_from_the_command_line():
    r = parse_reference("square:0.8:1.6:10")
    np.testing.assert_array_equal(r.sample([1.0])[:, 0], [1.6])
    assert parse_reference("step") == "step"
    s = parse_reference("steps:0=1,2=3")
    np.testing.assert_array_equal(s.sample([1.0, 3.0])[:, 0], [1.0, 3.0])
    with pytest.raises(InvalidParameterError, match="square:LOW:HIGH:PERIOD"):
        parse_reference("square:1")


def test_a_non_finite_reference_names_its_first_bad_sample_and_output(readme_tank):
    from nimc_toolbox.references import reference_signal

    tank = readme_tank()

    t = np.arange(5) * 0.5
    values = np.array([1.0, 1.1, np.nan, 1.2, np.inf])
    with pytest.raises(
        InvalidParameterError,
        match=r"2 of 5 samples are not, the first at "
        r"sample 2 \(t = 1\), output 'h', value nan",
    ):
        reference_signal(values, tank, t)
    with pytest.raises(InvalidParameterError, match=r"5 of 5 samples .* sample 0 \(t = 0\)"):
        reference_signal(lambda tk: np.nan, tank, t)
