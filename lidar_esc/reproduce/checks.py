"""Acceptance checks of the reproduction: PASS only when the measurement is evidence."""

from __future__ import annotations

from dataclasses import dataclass

PASS, FAIL, NO_EVIDENCE = "PASS", "FAIL", "no evidence"


@dataclass(frozen=True)
class Check:
    name: str
    measured: str
    verdict: str  # PASS, FAIL or "no evidence" (the measurement cannot decide it)
    reason: str = ""

    @staticmethod
    def of(name: str, measured: str, ok: bool, reason: str = "") -> Check:
        """PASS or FAIL; ``reason`` is the measured why, kept for a FAIL only."""
        return Check(name, measured, PASS if ok else FAIL, "" if ok else reason)


def table(header: list[str], rows: list[list]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return "\n".join(lines)


def checks_table(checks: list[Check]) -> str:
    return table(["check", "measured", "result", "why"],
                 [[c.name, c.measured, c.verdict, c.reason] for c in checks])
