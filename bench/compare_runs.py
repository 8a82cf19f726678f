"""Same seed, same numbers? Compares two run directories bitwise: every agent's eval curve (summary.json) and the
transfer and re-injection events (events.jsonl, its code records aside). Exit 0 when both are equal.

    python bench/compare_runs.py RUN_BEFORE RUN_AFTER
"""

import json
import sys

a, b = (json.load(open(f"{d}/summary.json")) for d in sys.argv[1:3])


def _events(d: str) -> list[dict]:
    """The transfer and re-injection events; the code records (kind: code) name the commit, which is what may
    differ. A transfer's measured score gap is ``score_gap`` (``gap`` in runs made before the field's rename)."""
    out = []
    for line in open(f"{d}/events.jsonl").read().splitlines():
        event = json.loads(line)
        if event.get("kind") == "code":
            continue
        if event.get("kind") == "transfer" and "gap" in event:
            event["score_gap"] = event.pop("gap")
        out.append(event)
    return out


ea, eb = (_events(d) for d in sys.argv[1:3])
same = a["curves"] == b["curves"]
print(
    "curves bitwise equal:",
    same,
    "| transfers",
    a["transfers"],
    b["transfers"],
    "| events equal:",
    ea == eb,
    "| local_fraction",
    a["local_fraction"],
    b["local_fraction"],
    "| updates",
    a["global_updates"],
    b["global_updates"],
)
for name in a["curves"]:
    print(name, [s for _, s in a["curves"][name]][:12])


def _commits(d: str) -> set:
    """The commits the run's parts were made on (events.jsonl's code records), with a dirty tree marked."""
    out = set()
    for line in open(f"{d}/events.jsonl").read().splitlines():
        event = json.loads(line)
        if event.get("kind") == "code":
            out.add(f"{event.get('commit')}{'+dirty' if event.get('dirty') else ''}")
    return out


# equal curves prove nothing when both sides ran the same code: say which code each side ran
ca, cb = _commits(sys.argv[1]), _commits(sys.argv[2])
print("code:", ", ".join(sorted(ca)) or "not recorded", "->", ", ".join(sorted(cb)) or "not recorded")
if ca and ca == cb:
    print("warning: both runs were made on the same code: equal curves are no proof of a change", file=sys.stderr)
sys.exit(0 if same and ea == eb else 1)
