import numpy as np

from nimc_toolbox.simulation import Recorder


def test_recorder_stacks_rows_and_drops_keys_missing_at_some_step():
    rec = Recorder()
    rec.record({"v": np.array([1.0, 2.0]), "a": 1.0, "only_first": 3})
    rec.record({"v": np.array([3.0, 4.0]), "a": 0.5})
    out = rec.arrays()
    np.testing.assert_array_equal(out["v"], [[1.0, 2.0], [3.0, 4.0]])
    np.testing.assert_array_equal(out["a"], [1.0, 0.5])
    assert "only_first" not in out
    assert list(rec.arrays(1)) == ["v", "a", "only_first"]
    assert Recorder().arrays() == {}
    assert len(rec) == 2
