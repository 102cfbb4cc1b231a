import numpy as np
import pytest

from nimc_toolbox import simulate
from nimc_toolbox.controllers import (
    NIMC,
    Adaptation,
    ExactInverse,
    FuzzyInverse,
    InverseModel,
    inverse_structure,
    seed_robot_structure,
)
from nimc_toolbox.controllers._features import interval_features
from nimc_toolbox.design import IdentificationRecipe, identify
from nimc_toolbox.exceptions import FileFormatError, InvalidParameterError
from nimc_toolbox.filters import design_filter
from nimc_toolbox.fuzzy import FBFRegressor
from nimc_toolbox.plants import Plant, make_stepper, seed_plant

F = design_filter(1.5, 0.9, rule="dissertation")


def test_inverse_structure_is_read_off_the_symbolic_inverse():
    theta, r = 0, 1
    lagr = inverse_structure(seed_plant("cylindrical_robot"))
    assert set(lagr[0]) == {(r, 0), (r, 1), (theta, 1), (theta, 2)}  # no r'' and no theta
    assert set(lagr[1]) == {(r, 0), (r, 2), (theta, 1)}  # eq 4.12's phi2
    assert set(seed_robot_structure()[0]) == {(r, 0), (r, 1), (r, 2), (theta, 1), (theta, 2)}
    assert inverse_structure(seed_plant("pendulum")) == [[(0, 0), (0, 1), (0, 2)]]


def test_fuzzy_inverse_calls_its_models_on_their_features():
    rng = np.random.default_rng(0)
    D = rng.uniform(-1, 1, size=(200, 2, 3))
    structure = [[(1, 0), (0, 2)], [(0, 0)]]
    m0 = FBFRegressor().fit(D[:, [1, 0], [0, 2]], D[:, 1, 0] * D[:, 0, 2])
    m1 = FBFRegressor().fit(D[:, [0], [0]], D[:, 0, 0] ** 2)
    inv = FuzzyInverse([m0, m1], 2, 2, structure)
    assert isinstance(inv, InverseModel)
    one = inv(D[5])
    np.testing.assert_allclose(
        one, [m0.predict(D[5:6, [1, 0], [0, 2]])[0], m1.predict(D[5:6, [0], [0]])[0]], rtol=1e-12
    )
    np.testing.assert_allclose(inv.predict(D[:10]), [inv(d) for d in D[:10]], rtol=1e-12)
    assert inv.n_rules == [25, 5]


def test_update_is_one_rls_step_per_model():
    rng = np.random.default_rng(1)
    D = rng.uniform(-1, 1, size=(50, 1, 3))
    model = FBFRegressor(input_range=[[-1, 1]] * 3).fit(D[:, 0], D[:, 0].sum(axis=1))
    inv = FuzzyInverse([model], 1, 2)
    before = model.theta_.copy()
    inv.update(D[0], np.array([5.0]), 1.0)
    assert model.n_updates_ == 1
    assert not np.allclose(model.theta_, before)
    inv.reset_covariance(3.0)
    np.testing.assert_array_equal(model.Q_, 3.0 * np.eye(125))


def test_save_and_load(tmp_path):
    rng = np.random.default_rng(2)
    D = rng.uniform(-1, 1, size=(80, 1, 3))
    inv = FuzzyInverse([FBFRegressor().fit(D[:, 0], D[:, 0, 2])], 1, 2)
    path = inv.save(tmp_path / "inv")
    assert path.name == "inv.npz"
    back = FuzzyInverse.load(path)
    np.testing.assert_array_equal(back.predict(D), inv.predict(D))
    assert back.structure == inv.structure
    assert back.operating_range is None  # stated by none, loaded as none
    ranged = FuzzyInverse(inv.models, 1, 2, operating_range=[(1e-3, 2e-3)])
    kept = FuzzyInverse.load(ranged.save(tmp_path / "ranged"))
    # the span relative adaptation thresholds are fractions of survives the file
    assert kept.operating_range == ((1e-3, 2e-3),)
    with pytest.raises(InvalidParameterError, match="already exists"):
        inv.save(path)  # never overwritten without a word
    inv.save(path, overwrite=True)
    model_file = inv.models[0].save(tmp_path / "model.npz")
    with pytest.raises(FileFormatError, match="FBFRegressor"):
        FuzzyInverse.load(model_file)  # a file of another kind says what it is
    # the first release's folder layout still loads
    folder = tmp_path / "old"
    folder.mkdir()
    inv.models[0].save(folder / "model_0.npz")
    (folder / "inverse.json").write_text(
        '{"n_outputs": 1, "order": 2, "structure": [[[0, 0], [0, 1], [0, 2]]]}'
    )
    np.testing.assert_array_equal(FuzzyInverse.load(folder).predict(D), inv.predict(D))


def test_bad_structures_raise():
    m = FBFRegressor().fit(np.zeros((3, 2)) + np.arange(3)[:, None], [0.0, 1.0, 2.0])
    with pytest.raises(InvalidParameterError, match="one FBF model per plant input"):
        FuzzyInverse([m], 2, 2)
    with pytest.raises(InvalidParameterError, match="outside D"):
        FuzzyInverse([m], 1, 2, [[(0, 0), (0, 3)]])
    with pytest.raises(InvalidParameterError, match="fitted on 2 inputs"):
        FuzzyInverse([m], 1, 2, [[(0, 0)]])


def test_interval_features_explain_a_held_input_exactly():
    """x'' = u: the mid-interval state and mean acceleration give back u."""
    dbl = Plant(lambda d, u, p: d[2] - u, order=2, outputs=["x"], inputs=["u"], parameters={})
    U = np.repeat(np.random.default_rng(3).standard_normal(10), 7)[:, None]
    _, X = make_stepper(dbl, 0.01, "cvodes").run(U, [0.1, 0.2])
    D = interval_features(X, 0.01, 1, 2)
    np.testing.assert_allclose(D[:, 0, 2], U[:, 0], atol=1e-8)
    np.testing.assert_allclose(D[:, 0, 0], 0.5 * (X[:-1, 0] + X[1:, 0]))


class Recorder(ExactInverse):
    """An exact inverse that records the on-line learning pairs it is handed."""

    def update(self, D, u, lam=None):
        self.pairs.append((D.copy(), np.array(u, dtype=float)))
        return False


def test_online_learning_pairs_are_exact_under_the_seed_discretisation():
    plant = seed_plant("pendulum", "4.2")
    inv = Recorder(seed_plant("pendulum"))
    inv.pairs = []
    c = NIMC(F, inv, formulation="dissertation", adaptation=Adaptation(error_threshold=0.0))
    simulate(plant, c, "square", 0.01, 5.0, "backward_difference")
    assert inv.pairs == []  # the controller adapts its own copy, never the given model
    inv = c.adapted_inverse
    assert len(inv.pairs) > 400
    true_inverse = plant.inverse()
    worst = max(abs(true_inverse(D)[0] - u[0]) for D, u in inv.pairs)
    assert worst < 1e-9  # (features of the realized outputs, applied input) fit the true plant


def test_identification_recipe_on_the_pendulum():
    res = identify(seed_plant("pendulum"), F, IdentificationRecipe.dissertation())
    assert res.features.shape == (1000, 1, 3) and res.targets.shape == (1000, 1)
    assert res.rank == [125] and np.isfinite(res.cond[0])
    assert res.relative_fit_rms[0] < 0.01
    again = identify(
        seed_plant("pendulum"), F, IdentificationRecipe.dissertation()
    )  # seeded: the same data and model
    np.testing.assert_array_equal(again.inverse.models[0].theta_, res.inverse.models[0].theta_)
    with pytest.raises(InvalidParameterError, match="formulation must be"):
        IdentificationRecipe(formulation="exact")
