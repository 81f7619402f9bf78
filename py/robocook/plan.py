"""The learned planner from Python: the decisions are the Rust planner's (``robocook run letter --planner learned``
runs the same code), the models are PyTorch's (:mod:`robocook.models`), and :func:`drive` runs it in the closed loop
of a :class:`robocook.sim.Cell`::

    import numpy as np, robocook
    from robocook import plan, sim
    target = np.load(robocook.data.real_data_dir() / "letters/R/target/target_300.npy")
    planner = plan.LearnedPlanner(target)                  # the shipped classifier, policies and dynamics models
    step = planner.plan(particles)                         # one decision: Step("act", "gripper_sym_rod", [...])
    run = plan.drive(sim.Cell(), planner)                  # perceive, plan, act until the planner is done
    run["final"], run["decisions"]

A decision weighs the classifier's three likeliest tools (and any other above p = 0.1): each with a dynamics model
and a policy is planned by its policy and its result predicted by its dynamics model; the one predicted nearest the
target (Chamfer + EMD) acts. ``docs/policy.md`` gives the stage ends and budgets.
"""
from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from robocook import _native

PlanFailed = _native.PlanFailed


@dataclass(frozen=True)
class Step:
    """What the planner wants next: ``kind`` is ``"act"`` (``tool`` with ``params``, in the tool's action space),
    ``"clear_scraps"`` or ``"done"``."""

    kind: str
    tool: str | None = None
    params: list[float] = field(default_factory=list)


def _shipped(kind: str, directory) -> dict:
    """Every shipped model of ``kind`` (``"dynamics"`` or ``"policy"``) in ``directory``, by tool."""
    from robocook import TOOLS
    from robocook.models import load_dynamics, load_policy, models_dir

    directory = Path(directory) if directory is not None else models_dir() / kind
    load = load_dynamics if kind == "dynamics" else load_policy
    return {t: load(t, directory) for t in TOOLS if (directory / f"{t}.json").is_file()}


class LearnedPlanner:
    """The learned planner towards ``target`` ((300, 3) float32, world frame, m).

    ``tools``: a list of tool names, one stage each, in order (a letter's ``tools.txt``); without it the tool
    classifier chooses (``classifier``: a loaded :class:`robocook.models.Classifier`, default the shipped one).
    ``policies`` and ``dynamics``: dicts of loaded models by tool (default every shipped one). ``cem_fallback``: CEM
    through the GNN plans a tool without a policy. ``max_actions``: the classifier's plan's budget. ``cell_config``:
    a cell configuration file (how the simulated cell places a tool's motion). Raises ``ValueError`` for a target
    that is not (300, 3) finite points, a recorded tool without a model, or a policy of another action space."""

    def __init__(self, target, *, tools=None, classifier=None, policies=None, dynamics=None, max_actions: int = 12,
                 cem_fallback: bool = False, seed: int = 0, cell_config=None, models=None) -> None:
        target = np.ascontiguousarray(target, dtype=np.float32)
        if target.shape != (300, 3) or not np.isfinite(target).all():
            raise ValueError(f"target: (300, 3) finite points expected, got shape {target.shape}"
                             + ("" if target.shape != (300, 3) else " with a non-finite point"))
        models = Path(models) if models is not None else None
        dynamics = dynamics if dynamics is not None else _shipped("dynamics", models and models / "dynamics")
        policies = policies if policies is not None else _shipped("policy", models and models / "policy")
        if tools is None and classifier is None:
            from robocook.models import load_classifier

            classifier = load_classifier(models and models / "classifier")
        if tools is not None:
            classifier = None
            tools = [str(t) for t in tools]
        self._core = _native.LearnedPlannerCore(
            target, dict(dynamics), dict(policies), classifier=classifier, tools=tools,
            max_actions=int(max_actions), cem_fallback=bool(cem_fallback), seed=int(seed),
            cell_config=None if cell_config is None else os.fspath(cell_config))

    def plan(self, particles) -> Step:
        """The next step for the dough's perceived ``particles`` ((300, 3) float32). Raises :class:`PlanFailed` when a
        model fails or a tool cannot be planned."""
        kind, tool, params = self._core.plan(np.ascontiguousarray(particles, dtype=np.float32))
        return Step(kind, tool, list(params))

    @property
    def decisions(self) -> list[dict]:
        """Every decision so far: the tool, the action, the candidates weighed, the distances (current, predicted,
        observed) and the time, as ``robocook run letter --json`` reports them."""
        return json.loads(self._core.decisions_json())


def drive(cell, planner: LearnedPlanner, *, max_steps: int = 40, perception_params=None) -> dict:
    """Runs ``planner`` in the closed loop of ``cell`` (a :class:`robocook.sim.Cell`): the cameras look, perception
    gives the 300 particles, the planner decides, the cell acts (fetching the tool, returning the one held), until the
    planner is done or ``max_steps`` steps were taken; the tool is put back at the end. Returns a dict: ``steps`` (the
    steps taken), ``particles`` (the perceived dough before each step and at the end), ``final`` (the last),
    ``decisions`` (the planner's), ``done`` (whether the planner finished)."""
    from robocook import perception

    if max_steps < 1:
        raise ValueError(f"max_steps: at least 1, got {max_steps}")

    def look() -> np.ndarray:
        return perception.perceive_views(cell.observe(), params=perception_params).particles

    seen, steps, done = [look()], [], False
    for _ in range(max_steps):
        step = planner.plan(seen[-1])
        if step.kind == "done":
            done = True
            break
        if step.kind != "act":
            raise PlanFailed(f"the simulated cell from Python cannot take a {step.kind!r} step")
        cell.apply(step.tool, step.params)
        steps.append(step)
        seen.append(look())
    cell.put_back()
    return {"steps": steps, "particles": seen, "final": seen[-1], "decisions": planner.decisions, "done": done}
