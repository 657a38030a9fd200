"""What the CLI calls the search (issue 23): ``--timing topp`` runs the nested search of
:mod:`planner.search.shaped`, not the GA, so its progress counts rounds, its summary
names the nested search, and ``--help`` says which options only the GA reads."""

from __future__ import annotations

import io

import pytest

import planner
from planner.cli.plan import get_argument_parser
from planner.cli.progress import search_progress
from planner.search.ga import GenerationRecord
from planner.search.shaped import MAX_ROUNDS
from planner.sim import kernel


class _Terminal(io.StringIO):
    encoding = "utf-8"

    def isatty(self) -> bool:
        return True


def _shown(plan) -> str:
    stream = _Terminal()
    with search_progress(plan, stream=stream) as progress:
        progress(GenerationRecord(1, 7, 1.0, 0.5))
    return stream.getvalue()


def test_topp_progress_counts_rounds_of_the_nested_search():
    text = _shown(planner.build_plan("planar3", timing="topp", controller="osc"))
    assert f"round 1/{MAX_ROUNDS}" in text
    assert "GA" not in text


def test_poly_progress_counts_ga_generations():
    plan = planner.build_plan("planar3")
    text = _shown(plan).replace("GA  1/", "GA 1/")  # the bar pads the count
    assert f"GA 1/{plan.search.generations}" in text
    assert "round" not in text


def _help_of(flag: str) -> str:
    parser = get_argument_parser()
    action = next(a for a in parser._actions if flag in a.option_strings)
    return action.help


@pytest.mark.parametrize("flag", ["--population", "--generations", "--elites", "--tolerance",
                                  "--stall-generations"])
def test_help_says_the_ga_options_are_unused_with_topp(flag):
    assert "unused by the nested search of --timing topp" in _help_of(flag)


def test_help_of_the_polish_names_both_searches():
    text = _help_of("--polish-resolution")
    assert "nested search" in text and "pure GA" not in text


@pytest.mark.skipif(not kernel.available(), reason="compiled kernel not built")
def test_topp_summary_names_the_nested_search():
    # a narrow interval whose lower end is feasible: one simulation per shape
    result = planner.plan("planar3", timing="topp", controller="osc", t_min=1.05, t_max=1.2)
    line = result.summary().splitlines()[1]
    assert "polish simulations after the nested search's best T_f" in line
    assert "GA" not in line
