"""What a run over a bus promises, and whether it kept the promise: the ``contract`` summary key.

A run over a bus is only worth its numbers if the exchange with the ECU went as its mode says:

* **lockstep** promises the in-process run bit for bit. That holds only if every tick was
  answered by exactly one valid command from one ECU. A late command (an answer to an earlier
  tick, or a second answer to this one: a second sender on the bus), an invalid one (failed
  length, E2E CRC or range) or a missed tick means another run would not give the same result.
* **realtime** promises that the ECU kept up with the wall clock, and that the commands were
  its own. The rule is stated here and nowhere else: at most :data:`REALTIME_MAX_MISS_RATE` of
  the ticks may end without their own command (a deadline miss; the plant then holds the last
  valid command, as a real actuator would), and no command may be foreign — a second answer to
  a tick, or an answer to no tick (:class:`abs_plant.app.CommandStats`): a real-time plant
  applies the first valid command of a tick, so a second sender's could be the one it used.

The plant judges its own run (it counted every command); the bench shows the verdict in its
table and fails a run that broke its contract.
"""

from __future__ import annotations

from typing import Any

#: Real time: the largest share of ticks that may miss their deadline for the run to count.
REALTIME_MAX_MISS_RATE = 0.01

LOCKSTEP_RULE = "every tick answered by exactly one valid command (no late, invalid or missed)"
REALTIME_RULE = (f"at most {REALTIME_MAX_MISS_RATE:.0%} of ticks miss their deadline, and "
                 "no command is foreign (a second answer to a tick)")


def lockstep_contract(*, ticks: int, missed: int, late: int, invalid: int) -> dict[str, Any]:
    """The lockstep verdict from the plant's command counts (module docstring)."""
    violations = {name: count for name, count in
                  (("missed_commands", missed), ("late_commands", late),
                   ("invalid_commands", invalid)) if count}
    return {"mode": "lockstep", "rule": LOCKSTEP_RULE, "met": not violations,
            "ticks": ticks, "violations": violations}


def realtime_contract(*, ticks: int, deadline_misses: int,
                      foreign_commands: int = 0) -> dict[str, Any]:
    """The real-time verdict: deadline misses against :data:`REALTIME_MAX_MISS_RATE`, and no
    foreign command."""
    rate = deadline_misses / ticks if ticks else 0.0
    return {"mode": "realtime", "rule": REALTIME_RULE,
            "met": rate <= REALTIME_MAX_MISS_RATE and foreign_commands == 0,
            "ticks": ticks, "deadline_misses": deadline_misses, "miss_rate": rate,
            "max_miss_rate": REALTIME_MAX_MISS_RATE, "foreign_commands": foreign_commands}


def describe_broken(contract: dict[str, Any]) -> str:
    """One clause saying how a contract was broken (empty when it was met)."""
    if contract.get("met", True):
        return ""
    if contract.get("mode") == "realtime":
        foreign = int(contract.get("foreign_commands") or 0)
        parts = []
        if contract["miss_rate"] > REALTIME_MAX_MISS_RATE:
            parts.append(f"{contract['deadline_misses']} of {contract['ticks']} ticks missed "
                         f"their deadline ({contract['miss_rate']:.1%})")
        if foreign:
            parts.append(f"{foreign} foreign commands (second answers to a tick: is another "
                         "sender on this bus?)")
        return f"{'; '.join(parts)} (the rule: {REALTIME_RULE})"
    parts = [f"{count} {name.replace('_', ' ')}" for name, count in
             contract.get("violations", {}).items()]
    hint = ""
    if contract.get("violations", {}).get("late_commands"):
        hint = " (late or second answers: is another ECU on this bus?)"
    return f"lockstep broken: {', '.join(parts)}{hint}"


def bus_lost_contract(mode: str, *, ticks: int) -> dict[str, Any]:
    """A run the bus gave out under: whatever its mode promised, it did not get to keep it."""
    return {"mode": mode, "rule": "the bus stays up until the run ends", "met": False,
            "ticks": ticks, "violations": {"bus_lost": 1}}
