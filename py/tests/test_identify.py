"""The material identified from probe observations (``robocook.sim.identify``): a search that runs, keeps the best,
and refuses what it cannot use."""
import numpy as np
import pytest

import robocook
from robocook import perception, sim


def _seen(material, tool, params):
    cell = sim.Cell(material=material, dx=0.01, camera_size=(320, 180))
    cell.apply(tool, params)
    cell.put_back()
    return perception.perceive_views(cell.observe()).particles


def test_a_short_search_returns_a_physical_material_no_worse_than_its_prior():
    probe = ("press_square", [0.0, 0.0, 0.012])
    seen = _seen("play_doh", *probe)
    found = sim.identify([(*probe, seen)], prior="dough", dx=0.01, evaluations=4, population=2, budget_s=120)
    assert found["name"] == "identified"
    assert found["score_m"] <= found["prior_score_m"]
    assert 0 < found["youngs_modulus"] and 0 < found["yield_stress"] and 0 <= found["poisson_ratio"] < 0.5
    assert found["evaluations"] >= 2


def test_bad_observations_are_refused():
    empty = np.zeros((0, 3), np.float32)
    with pytest.raises(robocook.SimInputError):
        sim.identify([], dx=0.01, evaluations=4, population=2)
    with pytest.raises(robocook.SimInputError):
        sim.identify([("press_square", [0.0, 0.0, 0.012], empty)], dx=0.01, evaluations=4, population=2)
    with pytest.raises(robocook.UnknownTool):
        sim.identify([("spoon", [0.0], np.zeros((5, 3), np.float32))], dx=0.01)
    with pytest.raises(robocook.ParameterOutOfBounds):
        sim.identify([("press_square", [0.5, 0.0, 0.012], np.zeros((5, 3), np.float32))], dx=0.01, evaluations=4,
                     population=2)
