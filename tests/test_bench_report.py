from __future__ import annotations

from haltnav_agent.bench.report import report_markdown


def test_false_halts_are_reported_per_episode_by_cause() -> None:
    def rec(task: str, setting: str, kinds: list[str], causes: dict[str, int]) -> dict[str, object]:
        return {"key": f"haltnav/{task}/L0/{setting}", "method": "haltnav", "task_id": task,
                "level": "L0", "setting": setting, "status": "succeeded", "sr": 1.0, "spl": 1.0,
                "os": 1.0, "ne": 0.5, "halt_kinds": kinds, "false_halts": sum(causes.values()),
                "false_halt_causes": causes}  # fmt: skip

    recs = [
        rec("a", "B", ["visual", "visual"], {"walker": 1, "none": 1}),
        rec("b", "B", [], {}),
        rec("a", "O", ["visual", "collision"], {"clutter": 1}),
    ]
    md = report_markdown(recs)
    head = next(line for line in md.splitlines() if "false: walker" in line)
    assert head.split(" | ")[5:10] == [
        "false halts", "false: walker", "false: clutter", "false: obstacle", "false: none",
    ]  # fmt: skip
    row_b = next(line for line in md.splitlines() if line.startswith("| haltnav | B | 2 |"))
    # Two B episodes: 1 visual halt and 1 false halt per episode, half of them at a walker.
    assert row_b.split(" | ")[3:10] == ["0.00", "1.00", "1.00", "0.50", "0.00", "0.00", "0.50"]
    row_o = next(line for line in md.splitlines() if line.startswith("| haltnav | O | 1 |"))
    assert row_o.split(" | ")[3:10] == ["1.00", "1.00", "1.00", "0.00", "1.00", "0.00", "0.00"]
