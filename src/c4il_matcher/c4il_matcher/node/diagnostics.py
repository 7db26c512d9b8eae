"""What matcher_node reports on ``/diagnostics``: the state of the correspondence and, per topic,
the stream's counters (received, skipped, published, dropped and their reasons); and its periodic
one-line progress log.

A topic's status is WARN while samples are being skipped or dropped (the counts moved since the
last report) and OK again once they are not.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from diagnostic_msgs.msg import DiagnosticStatus, KeyValue

from c4il_matcher.reward.model import CorrespondenceModel
from c4il_matcher.stream.batch_rewards import BatchRewardStream
from c4il_matcher.stream.reward_stream import RewardOut, RewardStream


class MatcherDiagnostics:
    """Builds the DiagnosticStatus list of one matcher; remembers the counts of the last report.

    :param node_name: the node's name (prefix of every status name).
    :param hardware_id: the node's fully qualified name.
    """

    def __init__(self, node_name: str, hardware_id: str) -> None:
        self.node_name = node_name
        self.hardware_id = hardware_id
        self._trouble: dict[str, tuple[int, int]] = {}  # (skipped, dropped) at the last report
        self._last_log_totals: tuple[int, ...] = ()

    def _status(self, name: str, level: bytes, message: str, values: Mapping[str, Any]) -> DiagnosticStatus:
        return DiagnosticStatus(
            level=level,
            name=f"{self.node_name}: {name}",
            message=message,
            hardware_id=self.hardware_id,
            values=[KeyValue(key=k, value=str(v)) for k, v in values.items()],
        )

    def statuses(
        self,
        *,
        model: CorrespondenceModel | None,
        waiting_for: Sequence[str],
        alignment: str,
        errors: Mapping[str, int],
        stream: RewardStream | BatchRewardStream | None,
        topics: Mapping[str, str],
        last: RewardOut | None,
    ) -> list[DiagnosticStatus]:
        """The statuses of one report.

        :param model: the correspondence in force (None while waiting for a robot description).
        :param waiting_for: the description topics still awaited (when ``model`` is None).
        :param topics: per stream role (expert, learner, learner_step, learner_batch, reward) its
            topic; a role with no topic ('') is not reported.
        :param last: the last reward published.
        """
        out = []
        if model is None:
            waiting = "waiting for " + ", ".join(waiting_for)
            out.append(self._status("correspondence", DiagnosticStatus.WARN, waiting, {"state": "waiting"}))
        else:
            corr = model.correspondence
            values = {
                "state": "ready",
                "solver": corr.solver,
                "solve_seconds": f"{corr.solve_seconds:.6f}",
                "pairs": " ".join(f"{a}:{b}" for a, b in corr.named_pairs()),
                "alignment": alignment,
                "errors": sum(errors.values()),
                **{f"errors.{k}": v for k, v in sorted(errors.items())},
            }
            message = f"{len(corr.pairs)} pairs, solved in {corr.solve_seconds * 1e3:.2f} ms"
            out.append(self._status("correspondence", DiagnosticStatus.OK, message, values))
        if stream is None:
            return out
        for role, topic in topics.items():
            if not topic:
                continue
            c = stream.counts[role]
            counts: dict[str, Any] = {"topic": topic}
            counts.update({k: c[k] for k in ("received", "skipped", "published", "dropped")})
            counts.update({k: v for k, v in sorted(c.items()) if "." in k or k == "used"})
            if role == "reward":
                counts["pending"] = stream.n_pending
                counts["expert_buffered"] = stream.n_expert_buffered
                if last is not None:
                    counts["last_reward"] = f"{last.reward:.6g}"
                    counts["last_distance"] = f"{last.distance:.6g}"
            trouble = (c["skipped"], c["dropped"])
            changed = trouble != self._trouble.get(role, (0, 0))
            self._trouble[role] = trouble
            level = DiagnosticStatus.WARN if changed else DiagnosticStatus.OK
            message = ", ".join(f"{k} {counts[k]}" for k in ("received", "skipped", "published", "dropped"))
            out.append(self._status(f"{role} {topic}", level, message, counts))
        return out

    def progress_line(self, stream: RewardStream | BatchRewardStream, last: RewardOut | None) -> str | None:
        """The progress log line; None while nothing moved since the last one (one line per period
        while samples flow, quiet otherwise)."""
        c = stream.counts
        published = c["reward"]["published"]
        totals = tuple(sum(counter.values()) for counter in c.values())
        if totals == self._last_log_totals:
            return None
        self._last_log_totals = totals
        last_text = f", last r={last.reward:.4f} d={last.distance:.4f}" if last is not None else ""
        republished = c["reward"]["republished"]
        again = f", {republished} again for re-sent steps" if republished else ""
        return (
            f"rewards {published} (dropped {c['reward']['dropped']}, pending {stream.n_pending}"
            f"{again}); "
            f"learner {c['learner']['received']} received / {c['learner']['skipped']} skipped; "
            f"expert {c['expert']['received']} / {c['expert']['skipped']}; "
            f"steps {c['learner_step']['received']}{last_text}"
        )
