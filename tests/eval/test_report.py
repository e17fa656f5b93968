"""Summaries and reports from verdicts: per-room rates, the paper's Avg, Markdown and PNG output."""

from __future__ import annotations

from evalminis import kitchen

from tapa_eval import report
from tapa_eval.judge import judge
from tapa_eval.runner import RunInfo, decode, encode, results, summarize
from tapa_eval.tasks import Task

GOOD = "Step 1. Grasp the apple (Target: apple)"
HALLUCINATED = "Step 1. Grasp the unicorn (Target: unicorn)"
COUNTERFACTUAL = "Step 1. Grasp the fridge (Target: fridge)"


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
