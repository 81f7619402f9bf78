"""The learned planner from Python (``robocook.plan``): the Rust planner's decisions over Python models, one decision
from numpy clouds and the closed loop of a simulated cell; bad targets, bad models and failing models are clear
errors."""
import numpy as np
import pytest

import robocook
from robocook import _native, plan, sim

ROD = "gripper_sym_rod"


@pytest.fixture(scope="module")
def letter_r(real_data):
    r = real_data / "letters/R"
    return np.load(r / "stages/000/surface_300.npy"), np.load(r / "target/target_300.npy")


class Classifier:
    """Says the rod gripper, whatever it sees."""

    def probabilities(self, current, target):
        p = np.full((len(current), 15), 0.01, np.float32)
        p[:, robocook.TOOLS.index(ROD)] = 0.86
        return p


class Policy:
    params = ["r", "theta", "d"]

    def __init__(self, action=(0.0, 0.3, 0.01)):
        self.action, self.asked = np.array([action], np.float32), 0

    def act(self, current, target):
        self.asked += 1
        return np.repeat(self.action, len(current), axis=0)


class Dynamics:
    """Predicts that any action lands on ``result``."""

    def __init__(self, result):
        self.result, self.calls = result.astype(np.float32), []

    def rollout(self, dough, tool):
        self.calls.append((dough.shape, tool.shape))
        return np.repeat(self.result[None, None], dough.shape[0], axis=0)


def test_one_decision_from_numpy_clouds_uses_the_python_models(letter_r):
    current, target = letter_r
    policy, dynamics = Policy(), Dynamics(target)
    p = plan.LearnedPlanner(target, classifier=Classifier(), policies={ROD: policy}, dynamics={ROD: dynamics})
    step = p.plan(current)
    assert (step.kind, step.tool) == ("act", ROD)
    assert np.allclose(step.params, [0.0, 0.3, 0.01], atol=1e-6)
    # the dynamics model saw the dough and the tool's 16 keyframes from the kinematic cell
    (dough_shape, tool_shape), = dynamics.calls
    assert dough_shape == (1, 300, 3) and tool_shape[:2] == (1, 16) and tool_shape[3] == 3
    d = p.decisions[0]
    assert d["tool"] == ROD and d["planned_by"] == "policy"
    assert d["predicted_cost_m"] < d["current_cost_m"]
    assert d["candidates"][0]["tool"] == ROD and abs(d["candidates"][0]["probability"] - 0.86) < 1e-6


def test_the_shipped_models_plan_a_recorded_letter(letter_r):
    current, target = letter_r
    p = plan.LearnedPlanner(target, tools=[ROD, "punch_circle"])
    step = p.plan(current)
    assert step.kind == "act" and step.tool in (ROD, "punch_circle")
    assert len(step.params) == 3 and all(np.isfinite(step.params))
    assert any(d["planned_by"] == "policy" for d in p.decisions)


def test_the_closed_loop_of_a_simulated_cell(letter_r):
    _, target = letter_r
    dynamics = Dynamics(target)
    p = plan.LearnedPlanner(target, classifier=Classifier(), policies={ROD: Policy()}, dynamics={ROD: dynamics},
                            max_actions=1)
    cell = sim.Cell(seed=0, dx=0.008, camera_size=(320, 180))
    run = plan.drive(cell, p)
    assert run["done"] and [s.tool for s in run["steps"]] == [ROD]
    assert len(run["particles"]) == 2 and run["final"].shape == (300, 3)
    assert cell.held is None, "the tool is back on its rack"
    acted = [d for d in run["decisions"] if d["params"]]
    assert len(acted) == 1 and acted[0]["observed_cost_m"] > 0, "the observed distance after the action is kept"
    assert "the plan's 1 actions done" in run["decisions"][-1]["stage_end"]
    with pytest.raises(ValueError, match="max_steps"):
        plan.drive(cell, p, max_steps=0)


def test_bad_targets_and_models_are_clear_errors(letter_r):
    current, target = letter_r
    models = dict(classifier=Classifier(), policies={ROD: Policy()}, dynamics={ROD: Dynamics(target)})
    with pytest.raises(ValueError, match=r"\(300, 3\)"):
        plan.LearnedPlanner(target[:200], **models)
    nan = target.copy()
    nan[3, 1] = np.nan
    with pytest.raises(ValueError, match="non-finite"):
        plan.LearnedPlanner(nan, **models)
    with pytest.raises(ValueError, match="2 parameters"):
        bad = Policy()
        bad.params = ["r", "theta"]
        plan.LearnedPlanner(target, classifier=Classifier(), policies={ROD: bad}, dynamics={ROD: Dynamics(target)})
    with pytest.raises(robocook.UnknownTool):
        plan.LearnedPlanner(target, tools=["spoon"], policies={}, dynamics={})
    with pytest.raises(ValueError, match="no dynamics model of press_square"):
        plan.LearnedPlanner(target, tools=["press_square"], policies={}, dynamics={})
    with pytest.raises(ValueError, match="a classifier or a list of tools"):
        _native.LearnedPlannerCore(target, {}, {})
    # a model that raises, or answers in the wrong shape: PlanFailed, saying which
    broken = Dynamics(target)
    broken.rollout = lambda dough, tool: (_ for _ in ()).throw(RuntimeError("out of memory"))
    p = plan.LearnedPlanner(target, tools=[ROD], policies={ROD: Policy()}, dynamics={ROD: broken})
    with pytest.raises(plan.PlanFailed, match="gripper_sym_rod dynamics model raised.*out of memory"):
        p.plan(current)
    short = Dynamics(target[:100])
    p = plan.LearnedPlanner(target, tools=[ROD], policies={ROD: Policy()}, dynamics={ROD: short})
    with pytest.raises(plan.PlanFailed, match=r"not \(B, S, 300, 3\)"):
        p.plan(current)
    with pytest.raises(ValueError):
        p.plan(current[:10, :2])
