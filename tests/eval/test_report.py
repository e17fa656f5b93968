"""Summaries and reports from verdicts: per-room rates, the paper's Avg, Markdown and PNG output."""

from __future__ import annotations

import msgspec
from evalminis import kitchen

from tapa_eval import report
from tapa_eval.judge import judge
from tapa_eval.runner import RunInfo, decode, encode, results, summarize
from tapa_eval.tasks import Task

GOOD = "Step 1. Grasp the apple (Target: apple)"
HALLUCINATED = "Step 1. Grasp the unicorn (Target: unicorn)"
COUNTERFACTUAL = "Step 1. Grasp the fridge (Target: fridge)"
NAVIGATED = "Step 1. Move to the counter (Target: counter)\nStep 2. Grasp the apple (Target: apple)"


def verdicts():
    task = Task(id="t", scene="Mini", instruction="-", goal=[["holding", "Apple"]])
    plans = [("Kitchen", GOOD), ("Kitchen", HALLUCINATED), ("Kitchen", GOOD), ("Kitchen", COUNTERFACTUAL)]
    plans += [("Bathroom", GOOD)]
    return [judge(task, plan, kitchen(), room) for room, plan in plans]


def test_rates_per_room_and_the_papers_average():
    s = summarize(verdicts())
    assert s.n_tasks == 5 and s.success_rate == 0.6
    assert (s.hallucination_rate, s.counterfactual_rate, s.executable_rate) == (0.2, 0.2, 0.6)
    assert set(s.per_room) == {"Kitchen", "Bathroom"}
    assert s.per_room["Kitchen"].success_rate == 0.5 and s.per_room["Bathroom"].success_rate == 1.0
    assert s.room_avg_success_rate == 0.75  # mean of the room rates, not of the tasks
    assert s.mean_plan_length == 1.0 and s.goal_condition_rate == 0.6


def test_markdown_and_chart():
    info = RunInfo(label="mini", tasks="t.jsonl", tasks_sha256="0" * 64, objects="truth", planner="file", seed=0)
    res = results(info, verdicts(), {"stages": {}}, [], [])
    md = report.markdown(res)
    assert "| mini | 50.00 | – | – | 100.00 | 75.00 |" in md  # rooms without tasks show a dash
    assert "| hallucination % | 25.00 | – | – | 0.00 | 20.00 |" in md
    assert "Grasp: Fridge cannot be picked up" in md
    png = report.chart([res, res], "two runs")
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and png == report.chart([res, res], "two runs")
    assert decode(encode(res)) == res


def _reach_verdicts():
    task = Task(id="t", scene="Mini", instruction="-", goal=[["holding", "Apple"]])
    plans = [("Kitchen", GOOD), ("Kitchen", NAVIGATED), ("Kitchen", COUNTERFACTUAL), ("Bathroom", NAVIGATED)]
    return [judge(task, plan, kitchen(), room) for room, plan in plans]


def test_the_summary_reports_both_success_rates_per_room_too():
    s = summarize(_reach_verdicts())
    assert (s.success_rate, s.reach_success_rate) == (0.75, 0.5)  # GOOD grasps without moving
    assert (s.counterfactual_rate, s.reach_counterfactual_rate) == (0.25, 0.5)
    assert (s.executable_rate, s.reach_executable_rate) == (0.75, 0.5)
    kitchen_room = s.per_room["Kitchen"]
    assert (round(kitchen_room.success_rate, 4), round(kitchen_room.reach_success_rate, 4)) == (0.6667, 0.3333)
    assert s.per_room["Bathroom"].reach_success_rate == 1.0
    assert s.room_avg_reach_success_rate == round((1 / 3 + 1) / 2, 6)
    assert s.room_avg_success_rate == round((2 / 3 + 1) / 2, 6)


def test_reports_show_both_verdicts_and_reach_can_be_the_headline():
    info = RunInfo(label="mini", tasks="t.jsonl", tasks_sha256="0" * 64, objects="truth", planner="file", seed=0)
    res = results(info, _reach_verdicts(), {"stages": {}}, [], [])
    md = report.markdown(res)
    assert "| mini | 66.67 | – | – | 100.00 | 83.33 |" in md  # headline: lenient, first
    assert "| mini (reach) | 33.33 | – | – | 100.00 | 66.67 |" in md
    assert "| success with reach % | 33.33 | – | – | 100.00 | 50.00 |" in md
    assert "| counterfactual with reach % | 66.67 | – | – | 0.00 | 50.00 |" in md
    assert "reach: step 1 Grasp: the Apple is not within reach" in md  # the first failure of GOOD
    assert report.table1_row(res)[1] == "66.67"
    strict = results(msgspec.structs.replace(info, reach=True), _reach_verdicts(), {"stages": {}}, [], [])
    md = report.markdown(strict)
    assert "| mini | 33.33 | – | – | 100.00 | 66.67 |" in md  # headline: reach, first
    assert "| mini (lenient) | 66.67 | – | – | 100.00 | 83.33 |" in md
    assert md.index("| mini | 33.33") < md.index("| mini (lenient)")
    assert "Headline (first row): the reach rule" in md
    assert report.table1_row(strict)[1] == "33.33"
    table = report.comparison_markdown([res, strict], "t.jsonl")
    assert "| mini (reach) | 33.33 |" in table and "| mini (lenient) | 66.67 |" in table
    assert decode(encode(strict)) == strict and decode(encode(strict)).run.reach
